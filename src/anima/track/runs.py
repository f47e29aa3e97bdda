"""Tracker run directories and the shipped tracker: whatever ``anima track eval|render`` calls RUN.

A run directory holds ``track.yaml`` (its :class:`TrackConfig`), ``checkpoint.pt`` (PPO, atomic, with the
hard-negative sampling state), ``progress.csv`` and ``tb/``. A shipped tracker is one checkpoint file
``assets/pretrained/track/<name>.pt`` written by :func:`ship_tracker`: the policy (weights in float16,
the observation normalizer in float32), the config and the training state, no optimizer.
"""

from __future__ import annotations

from pathlib import Path

import torch

from anima import checkpoint
from anima.checkpoint import load_run_payload, save_checkpoint
from anima.config import config_from_dict
from anima.errors import CheckpointError
from anima.paths import PRETRAINED
from anima.rl import GaussianMLPPolicy
from anima.rl.ppo import policy_from_payload
from anima.track.config import TrackConfig

SHIPPED = PRETRAINED / "track"
CONFIG_FILE = "track.yaml"
CHECKPOINT_FILE = "checkpoint.pt"
SHIPPED_FORMAT = "anima.track.policy/1"


def shipped_names() -> list[str]:
    return checkpoint.shipped_names(SHIPPED)


def load_tracker(run: str | Path) -> tuple[TrackConfig, GaussianMLPPolicy, dict]:
    """(config, policy, training state) of a run directory, a checkpoint file or a shipped name."""
    payload, _ = load_run_payload(run, CHECKPOINT_FILE, SHIPPED)
    cfg_dict = payload.get("extra", {}).get("track")
    if not cfg_dict or payload.get("policy_kwargs") is None:
        raise CheckpointError(f"{run}: not a tracker checkpoint")
    return config_from_dict(TrackConfig, cfg_dict), policy_from_payload(payload, run), payload.get("state", {})


def ship_tracker(run: str | Path, out: str | Path, info: dict | None = None) -> Path:
    """Write the compact file of a tracker run that ``load_tracker`` (and every ``RUN`` argument) reads.

    Weight matrices are stored in float16 (half the bytes; ``load_state_dict`` casts them back), the
    normalizer statistics and other vectors in float32, since a rounded mean/std would shift every input.
    """
    payload, _ = load_run_payload(run, CHECKPOINT_FILE, SHIPPED)
    if payload.get("extra", {}).get("track") is None or payload.get("policy_kwargs") is None:
        raise CheckpointError(f"{run}: not a tracker checkpoint")
    weights = {k: (v.half() if _is_weight_matrix(v) else v) for k, v in payload["policy"].items()}
    state = {k: payload.get("state", {}).get(k) for k in ("iteration", "env_steps", "elapsed_s")}
    shipped = {"format": SHIPPED_FORMAT, "policy_kwargs": payload["policy_kwargs"], "policy": weights,
               "extra": {"track": payload["extra"]["track"]}, "state": state, "info": info or {}}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, shipped)
    return out


def _is_weight_matrix(value: object) -> bool:
    return isinstance(value, torch.Tensor) and value.is_floating_point() and value.dim() >= 2
