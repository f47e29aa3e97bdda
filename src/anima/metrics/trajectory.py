"""Trajectory forecasting metrics (AgentFormer, thesis ch. 10.4), as pure numpy functions.

Plain L2 distances in meters (the squared norm in the thesis formula is a typo; the standard protocol and
the official evaluation use the plain norm). Best-of-K is taken per agent independently.
"""

from __future__ import annotations

import numpy as np


def displacement(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per-step L2 error ``||pred - gt||_2``.

    pred: [..., T, 2] meters, gt: broadcastable to pred. Returns [..., T] meters (no reduction).
    """
    return np.linalg.norm(np.asarray(pred, dtype=np.float64) - np.asarray(gt, dtype=np.float64), axis=-1)


def min_ade(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """minADE_K per agent: ``min_k (1/T) sum_t ||pred[k, n, t] - gt[n, t]||_2``.

    pred: [K, N, T, 2] meters (K samples), gt: [N, T, 2]. Returns [N] meters: the min over k is taken
    independently for each agent (marginal best-of-K). Average the result over items for a scene value.
    """
    return displacement(pred, gt[None]).mean(axis=-1).min(axis=0)


def min_fde(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """minFDE_K per agent: ``min_k ||pred[k, n, T-1] - gt[n, T-1]||_2``.

    pred: [K, N, T, 2] meters, gt: [N, T, 2]. Returns [N] meters, min over k per agent.
    """
    return displacement(pred[..., -1, :], gt[None, :, -1, :]).min(axis=0)


def constant_velocity(obs: np.ndarray, pred_len: int) -> np.ndarray:
    """Constant-velocity forecast: the last observed displacement repeated ``pred_len`` times.

    obs: [N, H, 2] meters with H >= 2. Returns [N, pred_len, 2] meters.
    """
    obs = np.asarray(obs, dtype=np.float64)
    vel = obs[:, -1] - obs[:, -2]
    steps = np.arange(1, pred_len + 1, dtype=np.float64)[None, :, None]
    return obs[:, -1:, :] + steps * vel[:, None, :]


def zero_velocity(obs: np.ndarray, pred_len: int) -> np.ndarray:
    """Zero-velocity forecast: the last observed position repeated. obs [N, H, 2] -> [N, pred_len, 2]."""
    obs = np.asarray(obs, dtype=np.float64)
    return np.repeat(obs[:, -1:, :], pred_len, axis=1)
