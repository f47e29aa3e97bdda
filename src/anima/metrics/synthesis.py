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
  one context (:func:`anima.metrics.forecast.apd`, the same definition in radians), for distinct seeds.
"""

from __future__ import annotations

import numpy as np

from anima.metrics import forecast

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
    """APD of ``K`` 2 s segments ``[K, 60, D]`` generated from one context with distinct seeds (rad)."""
    segments = np.asarray(segments)
    if segments.ndim != 3 or segments.shape[1] != HORIZON:
        raise ValueError(f"segments must be [K, {HORIZON}, D], got shape {segments.shape}")
    return forecast.apd(segments)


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
