"""Metrics of long-horizon motion synthesis (dual-policy control, thesis ch. 2, digest 2.4).

Inputs are joint-angle trajectories: ``[T, D]`` hinge angles in radians (cmu08: the 32 values of
``qpos[7:]``, the root excluded), and a set of ``K`` predicted futures ``[K, T, D]``. Per frame the error is
the L2 norm over the whole ``D``-vector of the angle differences, each wrapped to ``[-pi, pi)`` (a hinge at
``a`` and at ``a + 2 pi`` is the same pose). The horizon is fixed at ``HORIZON = 60`` frames (2 s at 30 Hz):
a shorter or longer trajectory is an error, not silently scored.

- ``MAE = (1 / F) sum_{t=1..F} || theta_t - theta^_t ||_2`` (mean over the F = 60 frames);
- ``FAE = || theta_F - theta^_F ||_2`` (the last frame);
- for a stochastic method both are averaged over its K samples (the mean, never the best of K), and a
  method's score is the mean over windows of its per-window values;
- ``APD`` of 2 s segments: the mean pairwise L2 distance between the K flattened ``[F, D]`` segments of
  one context or of distinct seeds (the definition of :func:`anima.metrics.forecast.apd`, in radians, with
  the angle differences wrapped);
- ``foot_sliding_mm`` of a simulated motion: the mean horizontal displacement per 30 Hz frame of a foot
  geom that touches the floor in both frames (:func:`foot_sliding_mm`).
"""

from __future__ import annotations

import numpy as np

HORIZON = 60


def _checked(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if pred.ndim != 3:
        raise ValueError(f"predictions must be [K, T, D] joint angles, got shape {pred.shape}")
    if gt.shape != pred.shape[1:]:
        raise ValueError(f"ground truth must be [T, D] = {pred.shape[1:]}, got shape {gt.shape}")
    if pred.shape[1] != HORIZON:
        raise ValueError(f"MAE/FAE use a {HORIZON}-frame (2 s) horizon, got {pred.shape[1]} frames")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(gt))):
        raise ValueError("joint angles contain NaN or inf")
    return pred, gt


def frame_angle_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """``[K, T]``: per sample and frame, the L2 norm over joints of the wrapped angle differences (rad)."""
    pred, gt = _checked(pred, gt)
    diff = (pred - gt[None] + np.pi) % (2 * np.pi) - np.pi
    return np.linalg.norm(diff, axis=2)


def mae(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean angle error of one window: the mean over the K samples of the mean over the 60 frames."""
    return float(frame_angle_errors(pred, gt).mean())


def fae(pred: np.ndarray, gt: np.ndarray) -> float:
    """Final angle error of one window: the mean over the K samples of the error at frame 60."""
    return float(frame_angle_errors(pred, gt)[:, -1].mean())


def segment_apd(segments: np.ndarray) -> float:
    """APD of ``K`` 2 s segments ``[K, 60, D]`` generated with distinct seeds (rad): the mean over the
    ``K (K - 1) / 2`` pairs of the L2 norm of their flattened difference, each angle difference wrapped to
    ``[-pi, pi)`` as in the MAE (two runs whose hinge angles differ by whole turns are the same motion)."""
    segments = np.asarray(segments, dtype=np.float64)
    if segments.ndim != 3 or segments.shape[1] != HORIZON:
        raise ValueError(f"segments must be [K, {HORIZON}, D], got shape {segments.shape}")
    k = len(segments)
    if k < 2:
        return 0.0
    i, j = np.triu_indices(k, 1)
    diff = (segments[i] - segments[j] + np.pi) % (2 * np.pi) - np.pi
    return float(np.linalg.norm(diff.reshape(len(i), -1), axis=1).mean())


def synthesis_scores(preds: np.ndarray, gts: np.ndarray) -> dict[str, float]:
    """``{"mae", "fae", "apd"}`` over windows: ``preds [N, K, 60, D]``, ``gts [N, 60, D]``, each the mean of
    the per-window values (APD 0 for a deterministic method, whose K copies coincide)."""
    if len(preds) != len(gts) or len(gts) == 0:
        raise ValueError(f"need as many (> 0) prediction sets as ground truths, got {len(preds)} and {len(gts)}")
    return {
        "mae": float(np.mean([mae(p, g) for p, g in zip(preds, gts, strict=True)])),
        "fae": float(np.mean([fae(p, g) for p, g in zip(preds, gts, strict=True)])),
        "apd": float(np.mean([segment_apd(p) for p in preds])),
    }


CONTACT_HEIGHT = 0.02
"""m: a foot geom whose lowest surface point is at most this high touches the floor (contact solvers let
geoms sink a few mm in, and a foot resting on the floor never sits exactly at z = 0)."""


def foot_sliding_mm(foot_xy: np.ndarray, foot_height: np.ndarray, continuous: np.ndarray | None = None,
                    contact_height: float = CONTACT_HEIGHT) -> float:
    """Foot sliding: the mean horizontal displacement (mm per frame) of a foot geom's center between two
    consecutive frames in both of which it touches the floor (lowest point <= ``contact_height`` m).

    Args:
        foot_xy: ``[T, F, 2]`` horizontal positions of the F foot geoms' centers, m.
        foot_height: ``[T, F]`` height of each geom's lowest surface point above the floor, m.
        continuous: ``[T - 1]`` bool, whether the step into each frame was simulated; a step into a reset
            (the body put back on a reference) is not a slide and is skipped. Default: all steps.

    Returns NaN when no foot touched the floor in two consecutive frames (there is nothing to measure).
    """
    foot_xy, foot_height = np.asarray(foot_xy, dtype=np.float64), np.asarray(foot_height, dtype=np.float64)
    if foot_xy.ndim != 3 or foot_xy.shape[2] != 2 or foot_height.shape != foot_xy.shape[:2]:
        raise ValueError(f"need foot_xy [T, F, 2] and foot_height [T, F], got {foot_xy.shape} and {foot_height.shape}")
    touching = foot_height <= contact_height
    pairs = touching[1:] & touching[:-1]
    if continuous is not None:
        continuous = np.asarray(continuous, dtype=bool)
        if continuous.shape != (len(foot_xy) - 1,):
            raise ValueError(f"continuous must be [T - 1] = [{len(foot_xy) - 1}], got {continuous.shape}")
        pairs &= continuous[:, None]
    if not pairs.any():
        return float("nan")
    steps = np.linalg.norm(np.diff(foot_xy, axis=0), axis=2)
    return float(1000.0 * steps[pairs].mean())
