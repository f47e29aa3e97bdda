"""KinPose pieces: the lifter is causal, its features are scale-free, the root placement is exact."""

from __future__ import annotations

import numpy as np
import torch

from anima.perceive.lifter import (
    FEATURES,
    CausalLifter,
    LifterArch,
    estimate_world,
    input_features,
    lift,
    place_root,
)

from .conftest import synthetic_cameras, synthetic_motion


def _model(widths=(3, 3)) -> CausalLifter:
    torch.manual_seed(0)
    return CausalLifter(LifterArch(widths, channels=16, dropout=0.0)).eval()


def test_receptive_field_and_output_shape():
    model = _model((3, 3, 3))
    assert model.arch.receptive_field == 27
    out = model(torch.randn(2, 26 + 5, FEATURES))
    assert out.shape == (2, 5, 15, 3)
    assert torch.all(out[:, :, 0] == 0)  # the pelvis is the origin


def test_lifter_is_causal_and_uses_the_past_window():
    model = _model((3, 3))
    features = np.random.default_rng(0).normal(size=(40, FEATURES)).astype(np.float32)
    base = lift(model, features)
    future = features.copy()
    future[25:] += 1.0
    np.testing.assert_allclose(lift(model, future)[:25], base[:25], atol=1e-6)  # nothing from later frames
    recent = features.copy()
    recent[20] += 1.0
    changed = np.abs(lift(model, recent) - base).max(axis=(1, 2)) > 1e-6
    assert not changed[:20].any() and changed[20:29].all() and not changed[29:].any()  # exactly RF = 9 frames


def test_features_ignore_distance_along_the_ray_but_see_the_pose():
    cam = synthetic_cameras()[0]
    joints = synthetic_motion(5)
    conf = np.ones((5, 15))
    near = input_features(cam.project(joints), conf, cam)
    # the same body twice as far along the ray through the pelvis: same shape up to perspective, same center
    pelvis_cam = cam.to_camera(joints[:, :1])
    far_cam = cam.to_camera(joints) - pelvis_cam + 2.0 * pelvis_cam
    far = input_features(cam.project(cam.to_world(far_cam)), conf, cam)
    np.testing.assert_allclose(far[:, :30], near[:, :30], atol=0.03)
    bent = joints.copy()
    bent[:, 4, 2] += 0.3  # raise a wrist
    assert np.abs(input_features(cam.project(bent), conf, cam)[:, :30] - near[:, :30]).max() > 0.1


def test_dropped_joints_do_not_move_the_features():
    cam = synthetic_cameras()[1]
    kp = cam.project(synthetic_motion(3))
    conf = np.ones((3, 15))
    conf[:, 7] = 0.0
    moved = kp.copy()
    moved[:, 7] = 0.0  # where a detector puts a joint it did not find
    np.testing.assert_allclose(input_features(moved, conf, cam), input_features(kp, conf, cam), atol=1e-12)


def test_root_placement_is_exact_for_a_perfect_lift():
    cam = synthetic_cameras()[2]
    joints = synthetic_motion(20)
    xc = cam.to_camera(joints)
    relative = xc - xc[:, :1]
    conf = np.ones((20, 15))
    conf[3, :13] = 0.0  # two joints left: still enough
    root = place_root(relative, cam.normalized(cam.project(joints)), conf)
    np.testing.assert_allclose(root, xc[:, 0], atol=1e-6)


def test_root_placement_holds_the_last_position_without_evidence():
    cam = synthetic_cameras()[0]
    joints = synthetic_motion(4)
    xc = cam.to_camera(joints)
    conf = np.ones((4, 15))
    conf[2, 1:] = 0.0
    root = place_root(xc - xc[:, :1], cam.normalized(cam.project(joints)), conf)
    np.testing.assert_allclose(root[2], root[1])
    np.testing.assert_allclose(root[3], xc[3, 0], atol=1e-6)


def test_estimate_world_with_a_perfect_lifter_returns_the_world_joints(monkeypatch):
    cam = synthetic_cameras()[1]
    joints = synthetic_motion(10)
    xc = cam.to_camera(joints)
    monkeypatch.setattr("anima.perceive.lifter.lift", lambda model, features: xc - xc[:, :1])
    out = estimate_world(None, cam.project(joints), np.ones((10, 15)), cam)
    np.testing.assert_allclose(out, joints, atol=1e-6)
