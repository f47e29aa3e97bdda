"""Tracker run directories and the shipped tracker: whatever ``anima track eval|render`` calls RUN.

A run directory holds ``track.yaml`` (its :class:`TrackConfig`), ``checkpoint.pt`` (PPO, atomic, with the
hard-negative sampling state), ``progress.csv`` and ``tb/``. A shipped tracker is one checkpoint file
``assets/pretrained/track/<name>.pt``.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from anima.atomic import atomic_write_text
from anima.checkpoint import load_checkpoint
from anima.config import config_from_dict, config_to_dict
from anima.errors import CheckpointError
from anima.paths import PRETRAINED
from anima.rl import GaussianMLPPolicy
from anima.track.config import TrackConfig

SHIPPED = PRETRAINED / "track"
CONFIG_FILE = "track.yaml"
CHECKPOINT_FILE = "checkpoint.pt"


def shipped_names() -> list[str]:
    return sorted(p.stem for p in SHIPPED.glob("*.pt"))


def save_run_config(run: Path, cfg: TrackConfig) -> None:
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run / CONFIG_FILE, yaml.safe_dump(config_to_dict(cfg), sort_keys=False))


def read_run_config(run: Path) -> dict:
    path = Path(run) / CONFIG_FILE
    return yaml.safe_load(path.read_text()) if path.is_file() else {}


def load_tracker(run: str | Path) -> tuple[TrackConfig, GaussianMLPPolicy, dict]:
    """(config, policy, training state) of a run directory, a checkpoint file or a shipped name."""
    path = Path(run)
    if path.is_dir():
        if not (path / CHECKPOINT_FILE).is_file():
            raise FileNotFoundError(f"{path}: no {CHECKPOINT_FILE} (has this run saved a checkpoint yet?)")
        payload = load_checkpoint(path / CHECKPOINT_FILE)
    elif path.is_file():
        payload = load_checkpoint(path)
    elif str(run) in shipped_names():
        payload = load_checkpoint(SHIPPED / f"{run}.pt")
    else:
        raise FileNotFoundError(f"{run}: not a tracker run directory, checkpoint or shipped tracker "
                                f"(shipped: {', '.join(shipped_names()) or 'none yet'})")
    cfg_dict = payload.get("extra", {}).get("track")
    if not cfg_dict or payload.get("policy_kwargs") is None:
        raise CheckpointError(f"{run}: not a tracker checkpoint")
    policy = GaussianMLPPolicy(**payload["policy_kwargs"])
    policy.load_state_dict(payload["policy"])
    policy.eval()
    return config_from_dict(TrackConfig, cfg_dict), policy, payload.get("state", {})
