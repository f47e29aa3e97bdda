"""The refinement unit: torch FK equals the IK's numpy FK, the reprojection gradient matches finite
differences, and a pose that reprojects exactly is left unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.humanoid import load_preset
from anima.perceive.ik import HumanEvaIK
from anima.perceive.refine import RefinementUnit, TorchKinematics, reprojection_gradient, reprojection_loss

from .conftest import synthetic_cameras
from .test_ik import hand_posed


@pytest.fixture(scope="module")
def skeleton():
    return load_preset("cmu08")


def _camera():
    cam = synthetic_cameras()[0]
    return torch.as_tensor(cam.R), torch.as_tensor(cam.t)


def test_torch_fk_matches_the_numpy_fk_of_the_ik(skeleton):
    root_pos, root_rot, angles = hand_posed(skeleton)
    angles = angles + np.random.default_rng(0).uniform(-0.5, 0.5, angles.shape)  # every hinge, x, y and z
    expected = HumanEvaIK(skeleton).points_at(root_pos, root_rot, angles)
    got = TorchKinematics(skeleton)(*(torch.as_tensor(a) for a in (root_pos, root_rot, angles)))
    np.testing.assert_allclose(got.numpy(), expected, atol=1e-12)


def test_the_reprojection_gradient_matches_finite_differences():
    rot, t = _camera()
    rng = np.random.default_rng(0)
    points = torch.as_tensor(rng.normal([0.3, 0.0, 1.0], 0.3, size=(2, 15, 3)))
    observed = torch.as_tensor(rng.normal(0.0, 0.2, size=(2, 15, 2)))
    confidence = torch.as_tensor(rng.uniform(0.0, 1.0, size=(2, 15)))
    grad = reprojection_gradient(points, observed, confidence, rot, t)
    eps = 1e-6
    for b, j, k in ((0, 0, 0), (1, 7, 2), (0, 14, 1)):
        step = torch.zeros_like(points)
        step[b, j, k] = eps
        plus = reprojection_loss(points + step, observed, confidence, rot, t)[b]
        minus = reprojection_loss(points - step, observed, confidence, rot, t)[b]
        assert grad[b, j, k].item() == pytest.approx(((plus - minus) / (2 * eps)).item(), rel=1e-6, abs=1e-9)


def test_a_pose_that_reprojects_exactly_is_left_unchanged(skeleton):
    rot, t = _camera()
    root_pos, root_rot, angles = (torch.as_tensor(a) for a in hand_posed(skeleton))
    torch.manual_seed(0)
    unit = RefinementUnit(skeleton, hidden=32)
    points = unit.fk(root_pos, root_rot, angles)
    cam = points @ rot.T + t
    exact = cam[..., :2] / cam[..., 2:3]
    confidence = torch.ones(points.shape[:2], dtype=torch.float64)
    assert reprojection_gradient(points, exact, confidence, rot, t).abs().max() < 1e-12
    pos, refined = unit(root_pos, root_rot, angles, exact, confidence, rot, t)
    torch.testing.assert_close(refined, angles, atol=1e-12, rtol=0)
    torch.testing.assert_close(pos, root_pos, atol=1e-12, rtol=0)
    moved = exact.clone()
    moved[:, 4] += 0.05  # one wrist seen elsewhere: now the pose changes
    assert not torch.allclose(unit(root_pos, root_rot, angles, moved, confidence, rot, t)[1], angles)


def test_smoothing_the_evidence_never_lets_a_dropped_joint_in():
    from anima.perceive.refine import Evidence, smooth_evidence

    t = 30
    observed = np.tile(np.array([0.1, -0.2]), (t, 15, 1)) + np.linspace(0, 0.03, t)[:, None, None]  # linear drift
    confidence = np.ones((t, 15))
    observed[12, 3], confidence[12, 3] = 0.0, 0.0  # dropped as OpenPose writes it: (0, 0), confidence 0
    ev = Evidence(observed, confidence, np.eye(3), np.zeros(3))
    smoothed = smooth_evidence(ev, 0.067, 30.0)
    expected = 0.1 + np.linspace(0, 0.03, t)[12]  # the drift at frame 12, from its neighbours only
    assert smoothed.observed[12, 3, 0] == pytest.approx(expected, abs=2e-3)
    assert 0.0 < smoothed.confidence[12, 3] < 1.0 and smoothed.confidence[12, 2] == pytest.approx(1.0)
    np.testing.assert_allclose(smoothed.observed[9:21, 0], observed[9:21, 0], atol=1e-9)  # linear: kept inside
    assert smooth_evidence(ev, 0.0, 30.0) is ev
