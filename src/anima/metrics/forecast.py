"""Metrics for stochastic motion forecasting (DSF / DLow, thesis ch. 8-9), HumanEva-I conventions.

All inputs are pose trajectories as flattened pose vectors: ``[T, V]`` with ``V = 3 * (J - 1)`` root-relative
joint coordinates in meters (root removed). A set of ``K`` predicted futures is ``[K, T, V]``. Every distance
below is a plain Euclidean (L2) norm, never squared and never divided by the joint count:

- per frame, the error is the L2 norm of the whole ``V``-vector (not the mean per-joint error);
- APD uses the L2 norm of the whole flattened ``T * V`` trajectory.

These are the conventions of PROTOCOLS.md (HumanEva-I); with them the zero-velocity baseline gives
ADE 0.564 / FDE 0.746 on the 190 test windows. Computations run in float64 whatever the input dtype.
"""

from __future__ import annotations

import numpy as np


def _as_set(pred: np.ndarray) -> np.ndarray:
    pred = np.asarray(pred, dtype=np.float64)
    if pred.ndim != 3:
        raise ValueError(f"predictions must be [K, T, V], got shape {pred.shape}")
    if not np.all(np.isfinite(pred)):
        raise ValueError("predictions contain NaN or inf")
    return pred


def _as_traj(gt: np.ndarray, like: np.ndarray) -> np.ndarray:
    gt = np.asarray(gt, dtype=np.float64)
    if gt.shape != like.shape[1:]:
        raise ValueError(f"ground truth must be [T, V] = {like.shape[1:]}, got shape {gt.shape}")
    if not np.all(np.isfinite(gt)):
        raise ValueError("ground truth contains NaN or inf")
    return gt


def apd(pred: np.ndarray) -> float:
    """Average Pairwise Distance, a diversity score (higher = more diverse).

    ``APD = 1 / (K (K - 1)) * sum_i sum_{j != i} || x_i - x_j ||_2`` with the norm over the whole flattened
    ``T * V`` trajectory (equivalently the mean over the ``K (K - 1) / 2`` unordered pairs).

    Args:
        pred: ``[K, T, V]`` predicted futures, meters.
    Returns:
        The mean pairwise distance, meters; 0.0 when ``K < 2`` (a deterministic method).
    """
    pred = _as_set(pred)
    k = pred.shape[0]
    if k < 2:
        return 0.0
    flat = pred.reshape(k, -1)
    sq = np.sum(flat**2, axis=1)
    d2 = np.maximum(sq[:, None] + sq[None, :] - 2.0 * flat @ flat.T, 0.0)
    dist = np.sqrt(d2)
    iu = np.triu_indices(k, 1)
    return float(dist[iu].mean())


def _frame_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """``[K, T]`` L2 norm over V of ``pred - gt`` per sample and frame."""
    return np.linalg.norm(pred - gt[None], axis=2)


def ade(pred: np.ndarray, gt: np.ndarray) -> float:
    """Average Displacement Error of the best of ``K`` samples.

    ``ADE = min_k (1 / T) * sum_t || xhat^t - x_k^t ||_2``, the norm over the full ``V``-vector per frame.

    Args:
        pred: ``[K, T, V]`` predicted futures, meters.
        gt: ``[T, V]`` ground-truth future, meters.
    Returns:
        Meters: min over samples of the mean over frames.
    """
    pred = _as_set(pred)
    gt = _as_traj(gt, pred)
    return float(_frame_errors(pred, gt).mean(axis=1).min())


def fde(pred: np.ndarray, gt: np.ndarray) -> float:
    """Final Displacement Error of the best of ``K`` samples.

    ``FDE = min_k || xhat^T - x_k^T ||_2`` at the last frame, the norm over the full ``V``-vector.

    Args:
        pred: ``[K, T, V]`` predicted futures, meters.
        gt: ``[T, V]`` ground-truth future, meters.
    Returns:
        Meters: min over samples of the last-frame error.
    """
    pred = _as_set(pred)
    gt = _as_traj(gt, pred)
    return float(np.linalg.norm(pred[:, -1] - gt[-1][None], axis=1).min())


def _as_gt_set(gts: np.ndarray, like: np.ndarray) -> np.ndarray:
    gts = np.asarray(gts, dtype=np.float64)
    if gts.ndim != 3 or gts.shape[1:] != like.shape[1:] or gts.shape[0] < 1:
        raise ValueError(
            f"multimodal ground truth must be [M>=1, T, V] with [T, V] = {like.shape[1:]}, got shape {gts.shape}"
        )
    if not np.all(np.isfinite(gts)):
        raise ValueError("multimodal ground truth contains NaN or inf")
    return gts


def mmade(pred: np.ndarray, gts: np.ndarray) -> float:
    """Multimodal ADE: the ADE against each of ``M`` plausible futures, averaged over them.

    ``MMADE = (1 / M) * sum_m ADE(pred, xhat_m)``; the set ``{xhat_m}`` is built by
    :func:`multimodal_indices` (futures of test windows whose last observed pose is within 0.5 m).

    Args:
        pred: ``[K, T, V]`` predicted futures, meters.
        gts: ``[M, T, V]`` multimodal ground-truth futures (the window's own future included), meters.
    Returns:
        Meters: the mean over the ``M`` futures of the best-of-K ADE.
    """
    pred = _as_set(pred)
    gts = _as_gt_set(gts, pred)
    err = np.linalg.norm(pred[None] - gts[:, None], axis=3)  # [M, K, T]
    return float(err.mean(axis=2).min(axis=1).mean())


def mmfde(pred: np.ndarray, gts: np.ndarray) -> float:
    """Multimodal FDE: ``MMFDE = (1 / M) * sum_m FDE(pred, xhat_m)``.

    Args:
        pred: ``[K, T, V]`` predicted futures, meters.
        gts: ``[M, T, V]`` multimodal ground-truth futures, meters.
    Returns:
        Meters: the mean over the ``M`` futures of the best-of-K final-frame error.
    """
    pred = _as_set(pred)
    gts = _as_gt_set(gts, pred)
    err = np.linalg.norm(pred[None, :, -1] - gts[:, None, -1], axis=2)  # [M, K]
    return float(err.min(axis=1).mean())


def multimodal_indices(last_poses: np.ndarray, threshold: float = 0.5) -> list[np.ndarray]:
    """For each window ``i``, the windows ``j`` with ``|| c_H^(j) - c_H^(i) ||_2 < threshold`` (``i`` included).

    Args:
        last_poses: ``[N, V]`` last observed pose vector of each test window, meters.
        threshold: strict L2 threshold, meters (0.5 in the DLow protocol).
    Returns:
        ``N`` integer index arrays, each sorted ascending and containing ``i``.
    """
    poses = np.asarray(last_poses, dtype=np.float64)
    if poses.ndim != 2:
        raise ValueError(f"last poses must be [N, V], got shape {poses.shape}")
    d = np.linalg.norm(poses[:, None] - poses[None], axis=2)
    return [np.flatnonzero(row < threshold) for row in d]


def forecast_metrics(preds: np.ndarray, gts: np.ndarray, mm_index: list[np.ndarray]) -> dict[str, float]:
    """APD, ADE, FDE, MMADE, MMFDE averaged over ``N`` test windows.

    Args:
        preds: ``[N, K, T, V]`` predicted futures per window, meters.
        gts: ``[N, T, V]`` ground-truth futures, meters.
        mm_index: per window, indices into ``gts`` of its multimodal ground truth (see
            :func:`multimodal_indices`).
    Returns:
        ``{"apd", "ade", "fde", "mmade", "mmfde"}``: each the mean over windows of the per-window value.
    """
    preds = np.asarray(preds)
    gts = np.asarray(gts)
    if preds.ndim != 4 or gts.ndim != 3 or preds.shape[0] != gts.shape[0] or preds.shape[2:] != gts.shape[1:]:
        raise ValueError(f"preds [N, K, T, V] and gts [N, T, V] disagree: {preds.shape} vs {gts.shape}")
    if len(mm_index) != gts.shape[0]:
        raise ValueError(f"mm_index has {len(mm_index)} entries for {gts.shape[0]} windows")
    rows = {"apd": [], "ade": [], "fde": [], "mmade": [], "mmfde": []}
    for i in range(gts.shape[0]):
        rows["apd"].append(apd(preds[i]))
        rows["ade"].append(ade(preds[i], gts[i]))
        rows["fde"].append(fde(preds[i], gts[i]))
        rows["mmade"].append(mmade(preds[i], gts[mm_index[i]]))
        rows["mmfde"].append(mmfde(preds[i], gts[mm_index[i]]))
    return {k: float(np.mean(v)) for k, v in rows.items()}
