"""Metrics of physics-based motion imitation, on joint positions of the simulated and reference humanoid.

Positions are arrays [T, J, 3] in meters (world frame, joint 0 = root); results are in millimeters.
"""

from __future__ import annotations

import numpy as np


def mpjpe_global_mm(pred: np.ndarray, ref: np.ndarray) -> float:
    """Global MPJPE: mean over frames and joints of ||p_tj - p^_tj||, in mm."""
    return float(1000.0 * np.linalg.norm(pred - ref, axis=-1).mean())


def mpjpe_mm(pred: np.ndarray, ref: np.ndarray) -> float:
    """Root-relative MPJPE: both poses translated so their roots coincide, then the global MPJPE (mm).

    The root joint itself (error 0 after alignment) is left out of the mean.
    """
    return mpjpe_global_mm(pred[:, 1:] - pred[:, :1], ref[:, 1:] - ref[:, :1])


def acceleration_error_mm(pred: np.ndarray, ref: np.ndarray) -> float:
    """Acceleration error: mean over frames and joints of ||a_tj - a^_tj|| with the second difference
    a_t = p_{t+1} - 2 p_t + p_{t-1}, in mm per frame^2 (the HMMR / VIBE convention; divide by dt^2 for
    mm/s^2). Needs at least 3 frames; returns 0 otherwise."""
    if len(pred) < 3:
        return 0.0
    acc_pred = pred[2:] - 2 * pred[1:-1] + pred[:-2]
    acc_ref = ref[2:] - 2 * ref[1:-1] + ref[:-2]
    return float(1000.0 * np.linalg.norm(acc_pred - acc_ref, axis=-1).mean())


def imitation_success(pred: np.ndarray, ref: np.ndarray, fell: bool, expected_frames: int,
                      threshold_m: float = 0.5) -> bool:
    """Success: the episode ran the whole clip (no fall, ``expected_frames`` frames) and the mean joint
    position error stayed below ``threshold_m`` on every frame."""
    if fell or len(pred) < expected_frames:
        return False
    per_frame = np.linalg.norm(pred - ref, axis=-1).mean(axis=-1)
    return bool(np.all(per_frame < threshold_m))
