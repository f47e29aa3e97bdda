"""GLAMR metrics on hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from anima.metrics.glamr import (
    accel_error_mm,
    best_of_samples_mm,
    g_mpjpe_mm,
    heading_align,
    pa_mpjpe_frames_mm,
    procrustes_align,
    window_starts,
)
from anima.motion.rotations import quat_from_axis_angle, quat_mul, quat_rotate

Z = np.array([0.0, 0.0, 1.0])


def _walk(t: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A 3-joint body walking along +X with heading 0: joints [T, 3, 3], root quats [T, 4]."""
    root = np.stack([0.05 * np.arange(t), np.zeros(t), np.full(t, 1.0)], axis=1)
    body = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, -0.5], [0.1, 0.0, 0.6]])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t, 1))
    return root[:, None] + body, quat


def _yaw(joints: np.ndarray, quat: np.ndarray, angle: float, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = quat_from_axis_angle(Z, angle)
    turned = quat_rotate(np.broadcast_to(q, (*joints.shape[:2], 4)), joints) + shift
    return turned, quat_mul(np.broadcast_to(q, quat.shape), quat)


def test_heading_align_undoes_yaw_and_xy_shift():
    joints, quat = _walk()
    moved, moved_q = _yaw(joints, quat, 1.1, np.array([3.0, -2.0, 0.0]))
    np.testing.assert_allclose(heading_align(moved, moved_q), heading_align(joints, quat), atol=1e-9)
    assert heading_align(joints, quat)[0, 0, :2] == pytest.approx([0.0, 0.0])
    assert heading_align(joints, quat)[0, 0, 2] == pytest.approx(1.0)  # height kept


def test_g_mpjpe_ignores_start_pose_but_not_height_or_drift():
    joints, quat = _walk()
    moved, moved_q = _yaw(joints, quat, -2.0, np.array([1.0, 5.0, 0.0]))
    assert g_mpjpe_mm(moved, moved_q, joints, quat) == pytest.approx(0.0, abs=1e-6)
    assert g_mpjpe_mm(joints + np.array([0, 0, 0.1]), quat, joints, quat) == pytest.approx(100.0)
    drift = joints + np.linspace(0, 0.2, len(joints))[:, None, None] * np.array([1.0, 0.0, 0.0])
    assert g_mpjpe_mm(drift, quat, joints, quat) == pytest.approx(100.0)  # mean of 0..200 mm


def test_procrustes_removes_similarity_transform():
    rng = np.random.default_rng(0)
    gt = rng.normal(size=(4, 6, 3))
    q = quat_from_axis_angle(np.array([0.6, 0.0, 0.8]), 0.7)
    pred = 1.3 * quat_rotate(np.broadcast_to(q, (*gt.shape[:2], 4)), gt) + np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(procrustes_align(pred, gt), gt, atol=1e-9)
    assert pa_mpjpe_frames_mm(pred, gt) == pytest.approx(np.zeros(4), abs=1e-6)


def test_pa_mpjpe_hand_case_and_no_reflection():
    # Two joints: after centring on joint 0, a bone of the right length in a different direction aligns
    # exactly; the frame's error is 0. A mirrored 3D body cannot be fitted by a reflection.
    gt = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])
    pred = np.array([[[5.0, 5, 5], [5.0, 7, 5]]])
    assert pa_mpjpe_frames_mm(pred, gt)[0] == pytest.approx(0.0, abs=1e-6)
    body = np.array([[[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]])
    mirrored = body * np.array([-1.0, 1.0, 1.0])
    assert pa_mpjpe_frames_mm(mirrored, body)[0] > 100.0


def test_accel_error_constant_acceleration():
    # joint 1 accelerates by 2 mm/frame^2 along x in the prediction, stays put in the ground truth
    t = np.arange(10, dtype=float)
    gt = np.zeros((10, 2, 3))
    gt[:, 1] = [0.0, 0.5, 0.0]
    pred = gt.copy()
    pred[:, 1, 0] = 0.5 * 0.002 * t**2
    assert accel_error_mm(pred, gt) == pytest.approx(1.0)  # 2 mm on joint 1, 0 on the pelvis: mean 1
    assert accel_error_mm(pred + np.arange(10)[:, None, None], gt) == pytest.approx(1.0)  # root motion cancels


def test_best_of_samples_and_windows():
    errs = np.array([[10.0, 30.0, 50.0], [20.0, 10.0, 10.0]])
    assert best_of_samples_mm(errs, np.array([False, True, True])) == pytest.approx(10.0)
    assert best_of_samples_mm(errs, np.array([True, False, False])) == pytest.approx(10.0)
    assert np.isnan(best_of_samples_mm(errs, np.zeros(3, dtype=bool)))
    assert window_starts(650, 300, 30) == [(0, 300), (300, 600), (600, 650)]
    assert window_starts(610, 300, 30) == [(0, 300), (300, 600)]
    assert window_starts(20, 300, 30) == [(0, 20)]
