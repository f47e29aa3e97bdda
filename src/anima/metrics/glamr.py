"""Metrics of global human motion recovery (GLAMR, thesis ch. 6, digest §6.4).

Joint positions are arrays ``[T, J, 3]`` in meters, world frame Z up, joint 0 the pelvis (root); root
rotations are wxyz quaternions ``[T, 4]``. Results are in millimeters.
"""

from __future__ import annotations

import numpy as np

from anima.motion.rotations import heading_angle


def heading_align(joints: np.ndarray, root_quat: np.ndarray) -> np.ndarray:
    """Joints ``[T, J, 3]`` re-expressed in the frame of the first frame's root heading and xy position.

    The translation moves frame 0's root (joint 0) to xy = 0 (height kept); the rotation about +Z undoes
    frame 0's heading (the yaw of the root's +X axis, :func:`anima.motion.rotations.heading_angle`). This is
    the per-window alignment of G-MPJPE: no full-rotation Procrustes, so tilt and height errors remain.
    """
    phi = float(heading_angle(root_quat[0]))
    c, s = np.cos(-phi), np.sin(-phi)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = np.array([joints[0, 0, 0], joints[0, 0, 1], 0.0])
    return (joints - origin) @ rot.T


def g_mpjpe_mm(pred: np.ndarray, pred_quat: np.ndarray, gt: np.ndarray, gt_quat: np.ndarray) -> float:
    """G-MPJPE of one window: mean over frames and joints of ``||p - p^||`` (mm) after aligning both motions
    with :func:`heading_align` at the window's first frame."""
    return float(1000.0 * np.linalg.norm(heading_align(pred, pred_quat) - heading_align(gt, gt_quat), axis=-1).mean())


def procrustes_align(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """The similarity transform (scale, rotation, translation) of ``pred [T, J, 3]`` that best fits ``gt``
    per frame in least squares (Umeyama 1991, reflections excluded): the aligned ``pred``."""
    mu_p, mu_g = pred.mean(axis=1, keepdims=True), gt.mean(axis=1, keepdims=True)
    x, y = pred - mu_p, gt - mu_g
    cov = np.einsum("tji,tjk->tik", y, x)  # [T, 3, 3] = sum_j y_j x_j^T
    u, sing, vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.ones_like(sing)
    fix[:, -1] = d
    rot = u @ (fix[:, :, None] * vt)
    var = (x**2).sum(axis=(1, 2))
    scale = (sing * fix).sum(axis=1) / np.maximum(var, 1e-12)
    return scale[:, None, None] * np.einsum("tij,tnj->tni", rot, x) + mu_g


def pa_mpjpe_frames_mm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """PA-MPJPE per frame ``[T]`` (mm): pelvis-centred joints, per-frame similarity alignment, then the mean
    joint error."""
    p, g = pred - pred[:, :1], gt - gt[:, :1]
    return 1000.0 * np.linalg.norm(procrustes_align(p, g) - g, axis=-1).mean(axis=1)


def accel_error_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    """Accel (mm/frame^2): mean over frames and joints of ``||(X_{t-1} - 2 X_t + X_{t+1}) - (same for GT)||``
    on pelvis-centred joints. Needs 3 frames; 0 otherwise."""
    if len(pred) < 3:
        return 0.0
    p, g = pred - pred[:, :1], gt - gt[:, :1]
    acc = (p[2:] - 2 * p[1:-1] + p[:-2]) - (g[2:] - 2 * g[1:-1] + g[:-2])
    return float(1000.0 * np.linalg.norm(acc, axis=-1).mean())


def best_of_samples_mm(per_frame: np.ndarray, frames: np.ndarray) -> float:
    """Best-of-N error on a frame subset: ``per_frame [N, T]`` errors of N samples, ``frames [T]`` bool;
    the smallest over samples of the mean over the chosen frames (NaN when no frame is chosen)."""
    if not frames.any():
        return float("nan")
    return float(per_frame[:, frames].mean(axis=1).min())


def window_starts(num_frames: int, window: int, min_frames: int) -> list[tuple[int, int]]:
    """Consecutive non-overlapping ``[start, stop)`` windows of ``window`` frames covering a sequence; a last
    shorter piece is kept when it has at least ``min_frames`` frames (else dropped)."""
    out = []
    for start in range(0, num_frames, window):
        stop = min(start + window, num_frames)
        if stop - start >= min_frames or start == 0:
            out.append((start, stop))
    return out
