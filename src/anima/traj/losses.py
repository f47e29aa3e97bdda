"""Loss terms of both AgentFormer stages (digest §10.1.12-13), as pure functions over tensors.

All trajectories are in normalized units (meters / traj_scale), ``valid`` [B, N] bool marks real agents.
Per-agent terms are averaged over the real agents of the whole batch.
"""

from __future__ import annotations

import torch
from torch import Tensor


def _agent_mean(per_agent: Tensor, valid: Tensor) -> Tensor:
    """Mean of [B, N] values over valid agents."""
    w = valid.float()
    return (per_agent * w).sum() / w.sum()


def reconstruction(pred: Tensor, gt: Tensor, valid: Tensor) -> Tensor:
    """L_mse: squared error summed over T and xy, averaged over agents ([C]: no 1/2 factor).

    pred, gt: [B, N, T, 2]. Returns a scalar.
    """
    return _agent_mean(((pred - gt) ** 2).sum(dim=(-1, -2)), valid)


def kl_free_bits(kl: Tensor, valid: Tensor, floor: float) -> Tensor:
    """KL term with a free-bits floor: per scene, the KL summed over dims averaged over agents,
    ``clamp_min(floor)`` (no gradient below the floor, [C]); then the mean over scenes.

    kl: [B, N] KL per agent (summed over latent dims). Returns a scalar.
    """
    w = valid.float()
    per_scene = (kl * w).sum(dim=1) / w.sum(dim=1)
    return per_scene.clamp_min(floor).mean()


def sampler_kl(kl_maps: Tensor, valid: Tensor, floor: float) -> Tensor:
    """Stage-2 KL term: per agent the KL of its K maps **summed** over k (the method's L_KL, digest §10.1.13
    [C]: the KL of all K * N codes over the agent count), then :func:`kl_free_bits` with ``floor``.

    kl_maps: [K, B, N] KL(r_k || prior) per map and agent (summed over latent dims). Returns a scalar.
    """
    return kl_free_bits(kl_maps.sum(dim=0), valid, floor)


def best_of_k(pred: Tensor, gt: Tensor, valid: Tensor) -> Tensor:
    """Variety loss ``min_k ||Yhat^(k) - Y||^2`` per agent, averaged over agents.

    pred: [K, B, N, T, 2], gt: [B, N, T, 2]. Returns a scalar.
    """
    err = ((pred - gt[None]) ** 2).sum(dim=(-1, -2))  # [K, B, N]
    return _agent_mean(err.min(dim=0).values, valid)


def diversity(pred: Tensor, valid: Tensor, sigma: float) -> Tensor:
    """DLow diversity: per agent, mean over pairs k1 != k2 of exp(-||Yhat^(k1) - Yhat^(k2)||^2 / sigma).

    pred: [K, B, N, T, 2] (K >= 2). Returns a scalar (lower is more diverse).
    """
    k = pred.shape[0]
    flat = pred.flatten(start_dim=3).permute(1, 2, 0, 3)  # [B, N, K, T*2]
    d2 = torch.cdist(flat, flat).pow(2)  # [B, N, K, K]
    off = ~torch.eye(k, dtype=torch.bool, device=pred.device)
    per_agent = torch.exp(-d2 / sigma)[..., off].mean(dim=-1)
    return _agent_mean(per_agent, valid)
