"""Sampling forecasts from a trained AgentFormer, and scoring forecasters on a list of windows.

A forecaster here is any callable ``(obs [B, N, H, 2] meters, valid [B, N], k) -> [K, B, N, T, 2]``; it
only ever receives the observed part of a window (``collate(..., with_future=False)``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from anima.checkpoint import load_checkpoint
from anima.config import config_from_dict
from anima.errors import CheckpointError
from anima.metrics.trajectory import constant_velocity, min_ade, min_fde
from anima.traj.batching import collate, plan_batches
from anima.traj.config import ModelConfig
from anima.traj.data import PRED_LEN, Window
from anima.traj.model import AgentFormer, TrajectorySampler

Forecaster = Callable[[torch.Tensor, torch.Tensor, int], torch.Tensor]


@dataclass
class Forecast:
    """A trained model ready to sample: the CVAE, and the stage-2 sampler when there is one.

    Noise comes from one generator seeded with ``seed`` when the forecaster is made: successive calls
    (batches) draw fresh noise, and the same forecaster made again repeats the same draws.
    """

    model: AgentFormer
    sampler: TrajectorySampler | None
    sampler_use_mean: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed)

    @torch.no_grad()
    def __call__(self, obs: torch.Tensor, valid: torch.Tensor, k: int) -> torch.Tensor:
        """K forecasts [K, B, N, T, 2] meters from obs [B, N, H, 2] meters.

        With a sampler whose K equals ``k``, its K latents are decoded; otherwise z is drawn from the
        learned prior.
        """
        self.model.eval()
        gen = self.generator
        origin, context, mem_mask = self.model.encode_past(obs, valid)
        b, n = valid.shape
        if self.sampler is not None and self.sampler.k == k:
            self.sampler.eval()
            pooled = context.view(b, -1, n, context.shape[-1]).mean(dim=1)
            eps = None if self.sampler_use_mean else torch.randn(b, self.sampler.z_dim, generator=gen)
            z = self.sampler(pooled, eps)[0]
        else:
            mu, logvar = self.model.prior(context, n)
            noise = torch.randn((k, *mu.shape), generator=gen)
            z = mu[None] + noise * (0.5 * logvar).exp()[None]
        return self.model.decode(z, obs[:, :, -1], origin, context, valid, mem_mask, self.model.cfg.pred_len)


def constant_velocity_forecaster(obs: torch.Tensor, valid: torch.Tensor, k: int) -> torch.Tensor:
    """The constant-velocity baseline as a forecaster: one deterministic sample repeated K times."""
    b, n, h, _ = obs.shape
    flat = constant_velocity(obs.reshape(b * n, h, 2).numpy(), PRED_LEN)
    pred = torch.from_numpy(flat.astype(np.float32)).view(b, n, PRED_LEN, 2)
    return pred[None].expand(k, -1, -1, -1, -1)


def load_forecast(path: str | Path, seed: int = 0) -> Forecast:
    """A :class:`Forecast` (noise seeded with ``seed``) from a run checkpoint or a shipped one."""
    payload = load_checkpoint(path)
    try:
        model_cfg = config_from_dict(ModelConfig, payload["model_cfg"])
        model = AgentFormer(model_cfg)
        model.load_state_dict(payload["model"])
        sampler = None
        if payload.get("sampler") is not None:
            sampler = TrajectorySampler(model_cfg, int(payload["num_samples"]))
            sampler.load_state_dict(payload["sampler"])
    except (KeyError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: not an AgentFormer checkpoint ({exc})") from exc
    model.eval()
    return Forecast(model, sampler, bool(payload.get("sampler_use_mean", True)), seed)


@dataclass
class Score:
    """minADE_K / minFDE_K (meters) of one scene, item count, and wall-clock of the forecasting."""

    ade: float
    fde: float
    items: int
    windows: int
    samples: int
    seconds: float

    @property
    def seconds_per_window(self) -> float:
        return self.seconds / max(self.windows, 1)


def evaluate(
    forecaster: Forecaster, windows: list[Window], k: int = 20, agents_per_batch: int = 512
) -> Score:
    """Score ``forecaster`` on ``windows``: per item the best of K (per agent), mean over items.

    Only the observed frames are passed to the forecaster; the future is used for scoring only.
    """
    sizes = np.array([w.num_agents for w in windows])
    ade, fde, seconds = [], [], 0.0
    for idx in plan_batches(sizes, agents_per_batch, None):
        group = [windows[i] for i in idx]
        batch = collate(group, with_future=False)
        start = time.perf_counter()
        pred = forecaster(batch.obs, batch.valid, k).numpy()  # [K, B, N, T, 2]
        seconds += time.perf_counter() - start
        for j, w in enumerate(group):
            p = pred[:, j, : w.num_agents]
            ade.append(min_ade(p, w.fut))
            fde.append(min_fde(p, w.fut))
    return Score(
        ade=float(np.concatenate(ade).mean()),
        fde=float(np.concatenate(fde).mean()),
        items=int(sizes.sum()),
        windows=len(windows),
        samples=k,
        seconds=seconds,
    )
