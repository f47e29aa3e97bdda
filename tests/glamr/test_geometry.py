"""Cameras, projection and the egocentric trajectory (EgoToGlobal inverts GlobalToEgo)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.glamr.geometry import (
    ego_to_global,
    ego_to_global_np,
    global_to_ego,
    look_at,
    project,
    project_torch,
    rot6d_to_matrix,
    to_heading_frame,
)
from anima.motion.rotations import heading_angle, quat_from_axis_angle, quat_mul, quat_to_matrix


def _path(t: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """A curving, bobbing root path with a tilted root."""
    s = np.arange(t) / 30.0
    pos = np.stack([np.cos(s), 2 * np.sin(0.7 * s), 1.0 + 0.05 * np.sin(6 * s)], axis=1)
    yaw = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.8 * s + 0.3)
    tilt = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.1 * np.sin(5 * s))
    return pos, quat_mul(yaw, tilt)


def test_ego_round_trip():
    pos, quat = _path()
    back_pos, back_quat = ego_to_global_np(global_to_ego(pos, quat))
    np.testing.assert_allclose(back_pos, pos, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(back_quat), quat_to_matrix(quat), atol=1e-9)


def test_ego_hand_example_walk_along_y():
    # heading 90 deg (facing +Y), 0.1 m per frame along +Y: in the heading frame every step is forward (+x)
    t = 5
    pos = np.stack([np.zeros(t), 0.1 * np.arange(t), np.full(t, 0.9)], axis=1)
    quat = np.tile(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2), (t, 1))
    ego = global_to_ego(pos, quat)
    np.testing.assert_allclose(ego[1:, :2], np.tile([0.1, 0.0], (t - 1, 1)), atol=1e-12)
    np.testing.assert_allclose(ego[:, 2], 0.9)
    np.testing.assert_allclose(ego[1:, 9:], np.tile([1.0, 0.0], (t - 1, 1)), atol=1e-12)  # no heading change
    np.testing.assert_allclose(ego[0, 9:], [0.0, 1.0], atol=1e-12)  # initial heading 90 deg
    np.testing.assert_allclose(rot6d_to_matrix(torch.tensor(ego[:, 3:9])).numpy(), np.tile(np.eye(3), (t, 1, 1)),
                               atol=1e-12)  # no tilt


def test_heading_frame_starts_at_origin_facing_x():
    pos, quat = _path()
    p, q = to_heading_frame(pos, quat)
    assert p[0, :2] == pytest.approx([0.0, 0.0])
    assert heading_angle(q[0]) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(p, axis=0), axis=1), np.linalg.norm(np.diff(pos, axis=0), axis=1))


def test_look_at_centres_target_and_keeps_camera_level():
    eye = np.array([[4.0, 1.0, 1.5], [0.0, -5.0, 2.0]])
    target = np.array([[0.0, 0.0, 1.0], [0.5, 0.5, 0.8]])
    rot, trans = look_at(eye, target)
    k = np.array([[1000.0, 0, 500], [0, 1000.0, 400], [0, 0, 1]])
    np.testing.assert_allclose(project(target[:, None], rot, trans, k)[:, 0], [[500, 400], [500, 400]], atol=1e-9)
    np.testing.assert_allclose(rot[:, 0, 2], 0.0, atol=1e-12)  # camera x axis horizontal: no roll
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.tile(np.eye(3), (2, 1, 1)), atol=1e-12)
    above = target + np.array([0.0, 0.0, 0.5])  # a point above the target appears higher in the image (smaller v)
    assert (project(above[:, None], rot, trans, k)[:, 0, 1] < 400).all()
    uv, depth = project_torch(torch.tensor(target[:, None]), torch.tensor(rot), torch.tensor(trans), torch.tensor(k))
    np.testing.assert_allclose(uv.numpy()[:, 0], [[500, 400], [500, 400]], atol=1e-9)
    np.testing.assert_allclose(depth.numpy()[:, 0], np.linalg.norm(target - eye, axis=1))


def test_torch_ego_to_global_is_differentiable_and_matches_numpy():
    pos, quat = _path(20)
    ego = torch.tensor(global_to_ego(pos, quat), requires_grad=True)
    p, _ = ego_to_global(ego)
    p[-1].sum().backward()
    assert torch.isfinite(ego.grad).all() and ego.grad[0].abs().sum() > 0  # the first step moves the last frame
    np.testing.assert_allclose(p.detach().numpy(), pos, atol=1e-9)


def test_straight_walk_at_one_meter_per_second_stays_straight():
    # 3 s facing +X at 1 m/s: every step is 1/30 m forward, no turn; EgoToGlobal gives the same straight line
    t = 90
    pos = np.stack([np.arange(t) / 30.0, np.zeros(t), np.full(t, 0.9)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t, 1))
    ego = global_to_ego(pos, quat)
    np.testing.assert_allclose(ego[1:, :2], np.tile([1 / 30, 0.0], (t - 1, 1)), atol=1e-12)
    back, _ = ego_to_global_np(ego)
    np.testing.assert_allclose(np.linalg.norm(np.diff(back[:, :2], axis=0), axis=1) * 30.0, 1.0, atol=1e-9)
    np.testing.assert_allclose(back[:, 1], 0.0, atol=1e-9)


def test_yaw_rotating_a_path_leaves_its_ego_steps_and_rotates_ego_to_global():
    pos, quat = _path()
    yaw = 1.1
    turn = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    rz = quat_to_matrix(turn)
    rot_pos, rot_quat = pos @ rz.T, quat_mul(np.broadcast_to(turn, quat.shape), quat)
    ego, ego_rot = global_to_ego(pos, quat), global_to_ego(rot_pos, rot_quat)
    np.testing.assert_allclose(ego_rot[1:], ego[1:], atol=1e-9)  # steps, height, tilt, turns: yaw-invariant
    back, back_quat = ego_to_global_np(ego_rot)
    np.testing.assert_allclose(back, rot_pos, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(back_quat), rz @ quat_to_matrix(quat), atol=1e-9)
