"""The virtual world: head camera placement, chained takes, props off the path."""

import mujoco
import numpy as np
import pytest

from anima.ego.world import (
    HEAD_CAMERA,
    PROP_CLEARANCE,
    HeadCamRenderer,
    add_props,
    build_world,
    chain_clips,
)
from anima.motion.rotations import heading_angle, quat_rotate


def test_camera_looks_along_the_head_pitched_down(walk_qpos):
    model = build_world(walk_qpos[:, :2], np.random.default_rng(0), 64, boxes=0, walls=0)
    renderer = HeadCamRenderer(model, 64)
    try:
        renderer.pose(walk_qpos[20])
        head_pos, head_quat = renderer.head_pose()
        cam_pos, cam_quat = renderer.camera_pose()
    finally:
        renderer.close()
    optical_axis = quat_rotate(cam_quat, np.array([0.0, 0.0, -1.0]))
    facing = quat_rotate(head_quat, np.array([0.0, 0.0, 1.0]))
    head_up = quat_rotate(head_quat, np.array([0.0, 1.0, 0.0]))
    angle = np.degrees(np.arccos(np.clip(optical_axis @ facing, -1, 1)))
    assert angle == pytest.approx(HEAD_CAMERA.pitch_down_deg, abs=1e-3)
    assert optical_axis @ head_up < 0  # pitched down, not up
    assert np.linalg.norm(cam_pos - head_pos) == pytest.approx(np.linalg.norm(HEAD_CAMERA.position), abs=1e-5)
    walking = walk_qpos[-1, :2] - walk_qpos[0, :2]
    assert facing[:2] @ walking > 0  # the head faces where the walk goes
    assert HEAD_CAMERA.focal_px(64) == pytest.approx(32.0)  # fovy 90 deg


def test_head_camera_image_changes_with_the_pose(walk_qpos):
    model = build_world(walk_qpos[:, :2], np.random.default_rng(0), 64)
    renderer = HeadCamRenderer(model, 64)
    try:
        renderer.pose(walk_qpos[0])
        first = renderer.frame().astype(int)
        renderer.pose(walk_qpos[25])
        later = renderer.frame().astype(int)
    finally:
        renderer.close()
    assert first.shape == (64, 64, 3)
    assert np.abs(first - later).mean() > 2.0


def test_chained_take_has_no_jump_at_the_seam(walk_qpos):
    a, b = walk_qpos[:30], walk_qpos[50:80].copy()
    b[:, :2] += [5.0, -3.0]  # far away and turned: the chain must bring it back
    take, starts = chain_clips([a, b], blend=6)
    assert starts == [0, 24] and len(take) == 30 + 30 - 6
    step = np.linalg.norm(np.diff(take[:, :3], axis=0), axis=1)
    normal = np.linalg.norm(np.diff(walk_qpos[:, :3], axis=0), axis=1).max()
    assert step.max() < 1.5 * normal
    seam_yaw = heading_angle(take[24:26, 3:7])
    assert abs(np.angle(np.exp(1j * (seam_yaw[1] - seam_yaw[0])))) < 0.1
    assert np.allclose(take[-1, 7:], b[-1, 7:])  # after the blend, the clip's own angles


def test_props_keep_clear_of_the_path():
    spec = mujoco.MjSpec()
    path = np.stack([np.linspace(0, 4, 50), np.zeros(50)], axis=1)
    placed = add_props(spec, path, np.random.default_rng(1), boxes=6, walls=2)
    model = spec.compile()
    assert placed == 8 == model.ngeom
    for g in range(model.ngeom):
        reach = np.linalg.norm(model.geom_size[g, :2])
        assert np.min(np.linalg.norm(path - model.geom_pos[g, :2], axis=1)) >= reach + PROP_CLEARANCE - 1e-9
