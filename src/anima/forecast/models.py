"""Checkpoint payloads <-> modules, and one ``Forecaster`` interface over the three models.

A forecasting checkpoint (written with :func:`anima.checkpoint.save_checkpoint`) is a dict::

    format "anima.forecast/1", model "cvae" | "dsf" | "dlow", dataset, spec (DatasetSpec fields),
    cvae_arch + cvae_state (the CVAE; frozen inside dsf/dlow checkpoints, so each is self-contained),
    arch + state (the DSF/DLow network), extra (DSF radius/scale), config, epoch, train_seconds,
    and, in run checkpoints only, optimizer and rng states for ``--resume``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.checkpoint import load_checkpoint
from anima.errors import CheckpointError
from anima.forecast.cvae import CVAEArch, MotionCVAE
from anima.forecast.data import DatasetSpec
from anima.forecast.dlow import DLowArch, DLowQNet, dlow_latents
from anima.forecast.dsf import DSFArch, DSFNet, greedy_dpp_map
from anima.forecast.losses import dpp_kernel

FORMAT = "anima.forecast/1"


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def _float_state(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.float() if v.is_floating_point() else v for k, v in state.items()}


def build_cvae(payload: dict[str, Any]) -> MotionCVAE:
    model = MotionCVAE(CVAEArch(**_tuples(payload["cvae_arch"])))
    model.load_state_dict(_float_state(payload["cvae_state"]))
    return model.eval()


def spec_from(payload: dict[str, Any]) -> DatasetSpec:
    return DatasetSpec(**_tuples(payload["spec"]))


def check_payload(payload: dict[str, Any], path: str | Path) -> dict[str, Any]:
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an anima forecasting checkpoint")
    return payload


def resolve_checkpoint(where: str | Path) -> Path:
    """A checkpoint file, or a run dir's model: ``best.pt`` (lowest validation loss), else ``checkpoint.pt``."""
    where = Path(where)
    if not where.is_dir():
        return where
    best = where / "best.pt"
    return best if best.is_file() else where / "checkpoint.pt"


class Forecaster:
    """``predict(past [B, H, V], k) -> [B, K, T, V]`` for a loaded cvae / dsf / dlow checkpoint."""

    def __init__(self, payload: dict[str, Any]):
        self.payload = payload
        self.model = payload["model"]
        self.spec = spec_from(payload)
        self.cvae = build_cvae(payload)
        self.net: torch.nn.Module | None = None
        if self.model == "dlow":
            self.net = DLowQNet(DLowArch(**payload["arch"]))
        elif self.model == "dsf":
            self.net = DSFNet(DSFArch(**payload["arch"]))
        if self.net is not None:
            self.net.load_state_dict(_float_state(payload["state"]))
            self.net.eval()

    @classmethod
    def load(cls, where: str | Path) -> Forecaster:
        path = resolve_checkpoint(where)
        return cls(check_payload(load_checkpoint(path), path))

    @property
    def budget(self) -> int | None:
        """The fixed sample count of dsf/dlow (N or K); None for the CVAE (any K)."""
        return None if self.net is None else int(self.net.arch.k if self.model == "dlow" else self.net.arch.n)

    @torch.no_grad()
    def latents(self, past: torch.Tensor, k: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[B, K, n_z]`` latent codes for ``past [B, H, V]``."""
        b, nz = past.shape[0], self.cvae.nz
        if self.model == "cvae":
            return torch.randn(b, k, nz, generator=generator)
        if k != self.budget:
            raise ValueError(f"this {self.model} checkpoint produces exactly {self.budget} samples, not {k}")
        if self.model == "dlow":
            a, bias = self.net(past)
            return dlow_latents(a, bias, torch.randn(b, nz, generator=generator))
        return self.net(past)

    @torch.no_grad()
    def predict(
        self, past: torch.Tensor | np.ndarray, k: int, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """``K`` futures per context: ``past [B, H, V]`` -> ``[B, K, t_pred, V]`` (float32, meters)."""
        past = torch.as_tensor(np.asarray(past, dtype=np.float32))
        z = self.latents(past, k, generator)
        return self.cvae.decode_many(past, z, self.spec.t_pred)

    @torch.no_grad()
    def dsf_select(self, past: torch.Tensor | np.ndarray, omega: float) -> list[list[int]]:
        """Greedy DPP MAP subsets (indices into the N DSF samples) per context, with base quality ``omega``."""
        if self.model != "dsf":
            raise ValueError("greedy DPP selection applies to dsf checkpoints only")
        past = torch.as_tensor(np.asarray(past, dtype=np.float32))
        z = self.net(past)
        x = self.cvae.decode_many(past, z, self.spec.t_pred)
        extra = self.payload["extra"]
        kernel = dpp_kernel(x, z, extra["dpp_scale"], extra["radius"], omega)
        return [greedy_dpp_map(kern.numpy()) for kern in kernel]


def shipped_payload(payload: dict[str, Any]) -> dict[str, Any]:
    """A small copy for the package: no optimizer/RNG state, float tensors stored as float16."""
    keep = {k: v for k, v in payload.items() if k not in ("optimizer", "rng")}
    for key in ("cvae_state", "state"):
        if key in keep:
            keep[key] = {k: v.half() if v.is_floating_point() else v for k, v in keep[key].items()}
    return keep


def arch_dict(arch: Any) -> dict[str, Any]:
    return dataclasses.asdict(arch)
