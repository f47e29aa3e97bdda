"""Hand examples for the pose-estimation metrics: each fails on a plausible bug of its definition."""

from __future__ import annotations

import numpy as np
import pytest

from anima.metrics.pose import (
    accel_error_mm,
    foot_points,
    foot_sliding_mm,
    ground_penetration_mm,
    mpjpe_mm,
    pa_mpjpe_mm,
)


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture
def pose() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.normal(0.0, 0.3, (4, 5, 3))


def test_mpjpe_hand_example_counts_the_root_in_the_mean():
    gt = np.zeros((1, 3, 3))
    pred = gt.copy()
    pred[0, 1] = [0.03, 0.04, 0.0]  # 50 mm on one of three joints (root included in J)
    assert mpjpe_mm(pred, gt) == pytest.approx(50.0 / 3)


def test_mpjpe_ignores_a_global_translation_but_not_a_joint_offset(pose):
    assert mpjpe_mm(pose + np.array([1.0, -2.0, 0.5]), pose) == pytest.approx(0.0, abs=1e-9)
    moved = pose.copy()
    moved[:, 2] += [0.0, 0.0, 0.1]
    assert mpjpe_mm(moved, pose) == pytest.approx(100.0 / 5)  # a norm per joint, not a squared or summed error


def test_pa_mpjpe_removes_rotation_scale_and_translation(pose):
    transformed = 1.7 * pose @ _rot_z(0.9).T + np.array([0.3, 0.2, -0.1])
    assert pa_mpjpe_mm(transformed, pose) == pytest.approx(0.0, abs=1e-6)
    assert mpjpe_mm(transformed, pose) > 50.0  # plain MPJPE does see it


def test_pa_mpjpe_scale_is_fitted_not_assumed():
    # pred is gt at half size: Procrustes without scale leaves 50 % of each joint's radius
    gt = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    assert pa_mpjpe_mm(0.5 * gt, gt) == pytest.approx(0.0, abs=1e-6)


def test_pa_mpjpe_is_invariant_to_rotating_the_prediction_but_not_to_deforming_it(pose):
    noisy = pose + np.random.default_rng(1).normal(0.0, 0.02, pose.shape)
    rotated = noisy @ _rot_z(2.0).T
    assert pa_mpjpe_mm(rotated, pose) == pytest.approx(pa_mpjpe_mm(noisy, pose), rel=1e-6)
    assert pa_mpjpe_mm(noisy, pose) > 1.0


def test_accel_hand_example():
    gt = np.zeros((3, 2, 3))
    pred = gt.copy()
    pred[1, 1, 0] = 0.001  # joint 1 bumps 1 mm at the middle frame: second difference -2 mm there
    assert accel_error_mm(pred, gt) == pytest.approx(2.0 / 2)  # mean over the 2 joints of the one frame


def test_accel_is_zero_for_a_constant_velocity_offset():
    t = np.arange(6, dtype=float)[:, None, None]
    gt = np.zeros((6, 2, 3))
    pred = gt + 0.01 * t * np.array([1.0, 0.0, 0.0])  # drifts linearly: no acceleration difference
    assert accel_error_mm(pred, gt) == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(accel_error_mm(pred[:2], gt[:2]))


def test_foot_sliding_hand_example_needs_contact_in_both_frames():
    # one foot: frames 0,1 on the ground moving 10 mm, frame 2 lifted (moves 50 mm, not counted)
    points = np.array([[[0.0, 0.0, 0.0]], [[0.006, 0.008, 0.0]], [[0.05, 0.008, 0.3]]])
    assert foot_sliding_mm(points) == pytest.approx(10.0)
    in_air = points + np.array([0.0, 0.0, 1.0])
    assert foot_sliding_mm(in_air) == 0.0


def test_foot_sliding_ignores_vertical_motion():
    points = np.array([[[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.015]]])  # rises within the contact band
    assert foot_sliding_mm(points) == 0.0


def test_ground_penetration_hand_example_and_up_axis():
    points = np.array([[[0.0, 0.0, -0.01], [0.0, 0.0, 0.2]], [[0.0, 0.0, -0.03], [0.0, 0.0, 0.1]]])
    assert ground_penetration_mm(points) == pytest.approx((10.0 + 30.0) / 4)
    flipped = points * [1.0, 1.0, -1.0]  # a Y-up or sign-flipped frame would make the lifted foot penetrate
    assert ground_penetration_mm(flipped) == pytest.approx((200.0 + 100.0) / 4)


def test_foot_points_lower_the_ankles():
    joints = np.zeros((1, 4, 3))
    joints[0, 2] = [0.1, 0.2, 0.08]
    joints[0, 3] = [0.4, 0.5, 0.07]
    soles = foot_points(joints, (2, 3), sole_offset_m=0.08)
    np.testing.assert_allclose(soles[0], [[0.1, 0.2, 0.0], [0.4, 0.5, -0.01]], atol=1e-12)
    assert ground_penetration_mm(soles) == pytest.approx(10.0 / 2)
