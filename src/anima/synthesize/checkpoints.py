"""Checkpoint payloads <-> predictors, and the shipped weights.

A synthesis checkpoint (:func:`anima.checkpoint.save_checkpoint`) is a dict::

    format "anima.synthesize/1", model (kappa | erd | aclstm), protocol, arch + state (the network),
    normalizer (feature mean / std), feature_names, fps, past, future, config, step, cpu_seconds, val,
    and in run checkpoints only: optimizer, rng, best_val_mae (for an exact ``--resume``).

A run directory holds ``checkpoint.pt`` (the latest state) and ``best.pt`` (the lowest validation MAE so
far); the run's model is ``best.pt``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.checkpoint import load_checkpoint
from anima.errors import CheckpointError
from anima.synthesize.data import PAST, Normalizer
from anima.synthesize.features import NUM_ROOT
from anima.synthesize.models import STOCHASTIC, build_model

FORMAT = "anima.synthesize/1"


def shipped_path(protocol: str, model: str) -> Path:
    from anima.paths import PRETRAINED

    return PRETRAINED / "synthesize" / f"{protocol}_{model}.pt"


def default_tracker(protocol: str, tracker: str = "") -> str:
    """The tracker a synthesis command uses: ``tracker`` when given, else the protocol's tracker fine-tuned in
    the dual loop when one is shipped (``synthesize/<protocol>_control.pt``, ``anima synthesize
    train-control``), else the shipped universal tracker."""
    if tracker:
        return tracker
    control = shipped_path(protocol, "control")
    return str(control) if control.is_file() else "tracker"


def resolve(where: str | Path) -> Path:
    """A checkpoint file, or a run directory's ``best.pt`` (else its ``checkpoint.pt``)."""
    where = Path(where)
    if not where.is_dir():
        return where
    best = where / "best.pt"
    return best if best.is_file() else where / "checkpoint.pt"


def read_payload(where: str | Path) -> dict[str, Any]:
    path = resolve(where)
    payload = load_checkpoint(path)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an anima synthesis checkpoint")
    return payload


def shipped_payload(payload: dict[str, Any]) -> dict[str, Any]:
    """A small copy for the package: no optimizer/RNG state, float tensors stored as float16."""
    keep = {k: v for k, v in payload.items() if k not in ("optimizer", "rng")}
    keep["state"] = {k: v.half() if v.is_floating_point() else v for k, v in payload["state"].items()}
    return keep


class Predictor:
    """A loaded model with its feature normalizer: raw-unit feature windows in, raw-unit futures out."""

    def __init__(self, payload: dict[str, Any]):
        self.payload = payload
        self.name: str = payload["model"]
        self.protocol: str = payload["protocol"]
        self.stochastic = STOCHASTIC[self.name]
        self.normalizer = Normalizer.from_dict(payload["normalizer"])
        with torch.random.fork_rng(devices=[]):  # building draws init weights: keep the caller's RNG as is
            self.model = build_model(self.name, payload["arch"])
        state = {k: v.float() if v.is_floating_point() else v for k, v in payload["state"].items()}
        self.model.load_state_dict(state)
        self.model.eval()

    @classmethod
    def load(cls, where: str | Path) -> Predictor:
        return cls(read_payload(where))

    @torch.no_grad()
    def forecast(self, past: np.ndarray, k: int, generator: torch.Generator | None = None) -> np.ndarray:
        """``K`` futures ``[B, K, 60, V]`` of raw-unit past features ``[B, PAST, V]``."""
        past = np.asarray(past, dtype=np.float32)
        if past.ndim != 3 or past.shape[1] != PAST or past.shape[2] != len(self.normalizer.mean):
            raise ValueError(f"past must be [B, {PAST}, {len(self.normalizer.mean)}], got shape {past.shape}")
        x = torch.from_numpy(self.normalizer.encode(past))
        out = self.model.forecast(x, k, generator).numpy()
        return self.normalizer.decode(out)


    @property
    def latent_size(self) -> int:
        """n_z of kappa's latent (a deterministic model has none)."""
        if not self.stochastic:
            raise ValueError(f"{self.name} is deterministic: it has no latent")
        return int(self.model.arch.nz)

    @torch.no_grad()
    def decode(self, past: np.ndarray, z: torch.Tensor) -> np.ndarray:
        """kappa's futures ``[B, K, 60, V]`` of raw-unit past features ``[B, PAST, V]`` for given latents
        ``z [B, K, n_z]`` (what :meth:`forecast` does after drawing ``z ~ N(0, I)``)."""
        if not self.stochastic:
            raise ValueError(f"{self.name} is deterministic: it takes no latent")
        x = torch.from_numpy(self.normalizer.encode(np.asarray(past, dtype=np.float32)))
        return self.normalizer.decode(self.model.decode(x, z).numpy())


def joint_angles(features: np.ndarray) -> np.ndarray:
    """The hinge-angle columns ``[..., D]`` of feature arrays ``[..., NUM_ROOT + D]``."""
    return np.asarray(features)[..., NUM_ROOT:]

