"""Metrics of 3D human pose estimation from 2D keypoints (SimPoE, thesis ch. 5, digest §5.4).

Joint positions are arrays ``[T, J, 3]`` in meters, world frame Z up with the ground at ``z = 0``, joint 0
the root (pelvis); results are in millimeters (Accel: mm per frame^2, at the sequence's own frame rate).

MPJPE, PA-MPJPE and Accel are computed on **root-centred** joints, averaged over all ``J`` joints (the
root's own error is 0 after centring and still counts in the ``1 / (T J)`` of the digest; this differs from
:func:`anima.metrics.imitation.mpjpe_mm`, which leaves the root out).

FS and GP are defined here on **foot points** ``[T, F, 3]`` in world coordinates: for a skeleton of joints,
the ankles lowered by the ankle's height above the sole (:func:`foot_points`); the SimPoE part measures
them on the humanoid's foot geoms with the same functions.
"""

from __future__ import annotations

import numpy as np

from anima.metrics.glamr import procrustes_align

FOOT_CONTACT_M = 0.02
"""A foot point is in contact when it is below this height (m). Joint-based foot points carry the pose
error and the heel-toe roll that an ankle cannot show, so the threshold is wider than the 5 mm the digest
suggests for mesh vertices."""


def _root_centred(joints: np.ndarray) -> np.ndarray:
    return joints - joints[:, :1]


def mpjpe_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    """MPJPE (mm): ``1/(T J) sum_t sum_j ||(X_tj - X_t,root) - (X^_tj - X^_t,root)||_2``."""
    return float(1000.0 * np.linalg.norm(_root_centred(pred) - _root_centred(gt), axis=-1).mean())


def pa_mpjpe_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    """PA-MPJPE (mm): MPJPE after the per-frame similarity transform (scale, rotation, translation) that best
    fits the root-centred prediction to the root-centred ground truth in least squares (Umeyama, no
    reflection; :func:`anima.metrics.glamr.procrustes_align`)."""
    p, g = _root_centred(pred), _root_centred(gt)
    return float(1000.0 * np.linalg.norm(procrustes_align(p, g) - g, axis=-1).mean())


def accel_error_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    """Accel (mm/frame^2): ``1/((T-2) J) sum ||(X_{t+1} - 2 X_t + X_{t-1}) - (X^_{t+1} - 2 X^_t + X^_{t-1})||_2``
    on root-centred joints. Sequences of fewer than 3 frames have no acceleration: NaN."""
    if len(pred) < 3:
        return float("nan")
    p, g = _root_centred(pred), _root_centred(gt)
    diff = (p[2:] - 2 * p[1:-1] + p[:-2]) - (g[2:] - 2 * g[1:-1] + g[:-2])
    return float(1000.0 * np.linalg.norm(diff, axis=-1).mean())


def foot_points(joints: np.ndarray, foot_joints: tuple[int, ...], sole_offset_m: float) -> np.ndarray:
    """The soles ``[T, F, 3]`` under the joints ``foot_joints`` (ankles): each joint lowered by
    ``sole_offset_m`` along world -Z."""
    points = joints[:, list(foot_joints)].copy()
    points[..., 2] -= sole_offset_m
    return points


def foot_sliding_mm(points: np.ndarray, contact_m: float = FOOT_CONTACT_M) -> float:
    """FS (mm): the mean horizontal (xy) displacement between frames t and t+1 of the foot points that are in
    contact (height ``z < contact_m``) in **both** frames. No such pair: 0 (nothing slides)."""
    if len(points) < 2:
        return 0.0
    contact = points[..., 2] < contact_m
    both = contact[1:] & contact[:-1]
    if not both.any():
        return 0.0
    step = np.linalg.norm(points[1:, :, :2] - points[:-1, :, :2], axis=-1)
    return float(1000.0 * step[both].mean())


def ground_penetration_mm(points: np.ndarray) -> float:
    """GP (mm): the mean over **all** foot points of all frames of the depth below the ground,
    ``mean(max(0, -z))`` (points above the ground count 0, so a motion that rarely penetrates scores low;
    the digest leaves this averaging choice open)."""
    return float(1000.0 * np.maximum(0.0, -points[..., 2]).mean())
