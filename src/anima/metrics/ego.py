"""Metrics for egocentric pose estimation and forecasting (thesis ch. 7, digest-generation §7.4).

Every input is a joint-angle trajectory ``[T, G]``: the non-root hinge angles of the humanoid (``qpos[7:]``,
radians), one row per frame at ``fps`` (30 Hz in the thesis and in ``anima ego``). Velocities and accelerations
are finite differences of those angles with ``h = 1 / fps``. Norms are plain L2 over the whole ``G``-vector
(not averaged per joint), except A_accl, which is the L1 norm divided by ``G``. Angle differences are plain
differences (mocap hinge angles are continuous, never wrapped at pi). Computations run in float64.

- ``e_pose = 1/T sum_t || p_t - p^_t ||_2`` (rad)
- ``e_vel = 1/(T-1) sum_t || v_t - v^_t ||_2`` with ``v_t = (p_{t+1} - p_t) / h`` (rad/s)
- ``a_accl = 1/((T-2) G) sum_t || a_t ||_1`` with ``a_t = (v_{t+1} - v_t) / h``, of the prediction only (rad/s^2;
  lower is smoother)
- ``e_pose_horizon(..., seconds)``: ``e_pose`` over the first ``round(seconds * fps)`` frames of a forecast
  (``e_pose_1s``, ``e_pose_3s``).

The thesis averages each metric over takes (sequences): :func:`mean_over_sequences` does that, unweighted.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def _pair(pred: np.ndarray, gt: np.ndarray, min_frames: int = 1) -> tuple[np.ndarray, np.ndarray]:
    pred = _trajectory(pred, min_frames, "prediction")
    gt = _trajectory(gt, min_frames, "ground truth")
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} must have the same [T, G] shape")
    return pred, gt


def _trajectory(x: np.ndarray, min_frames: int, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"{what} must be a [T, G] joint-angle trajectory, got shape {x.shape}")
    if x.shape[0] < min_frames:
        raise ValueError(f"{what} has {x.shape[0]} frame(s); this metric needs at least {min_frames}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{what} contains NaN or inf")
    return x


def velocities(angles: np.ndarray, fps: float) -> np.ndarray:
    """Forward differences ``(p_{t+1} - p_t) * fps``: ``[T, G]`` rad -> ``[T - 1, G]`` rad/s."""
    return np.diff(np.asarray(angles, dtype=np.float64), axis=0) * fps


def e_pose(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean over frames of the L2 norm of the joint-angle error: ``[T, G]``, ``[T, G]`` rad -> rad."""
    pred, gt = _pair(pred, gt)
    return float(np.linalg.norm(pred - gt, axis=1).mean())


def e_vel(pred: np.ndarray, gt: np.ndarray, fps: float = 30.0) -> float:
    """Mean over frames of the L2 norm of the joint-velocity error (finite differences), rad/s."""
    pred, gt = _pair(pred, gt, min_frames=2)
    return float(np.linalg.norm(velocities(pred, fps) - velocities(gt, fps), axis=1).mean())


def a_accl(pred: np.ndarray, fps: float = 30.0) -> float:
    """Smoothness: mean over frames of the L1 norm of the joint accelerations divided by G, rad/s^2."""
    pred = _trajectory(pred, 3, "prediction")
    accel = np.diff(velocities(pred, fps), axis=0) * fps
    return float(np.abs(accel).sum(axis=1).mean() / pred.shape[1])


def e_pose_horizon(pred: np.ndarray, gt: np.ndarray, seconds: float, fps: float = 30.0) -> float:
    """``e_pose`` over the first ``round(seconds * fps)`` forecast frames; the forecast must be that long."""
    frames = round(seconds * fps)
    pred, gt = _pair(pred, gt, min_frames=frames)
    return e_pose(pred[:frames], gt[:frames])


def mean_over_sequences(per_sequence: Iterable[dict[str, float]]) -> dict[str, float]:
    """The unweighted mean of each metric over sequences (the thesis averages over takes)."""
    rows = list(per_sequence)
    if not rows:
        raise ValueError("no sequence to average")
    return {key: float(np.mean([row[key] for row in rows])) for key in rows[0]}
