"""Run directories and shipped pretrained policies: whatever a command calls RUN.

A run directory holds ``imitate.yaml`` (its :class:`ImitateConfig`), ``checkpoint.pt`` (PPO, atomic,
checksummed), ``progress.csv`` and ``tb/``. A shipped policy is one checkpoint file under
``assets/pretrained/imitate/<name>.pt`` holding the policy and the config; its name works wherever a
RUN does (``anima evaluate walk``).
"""

from __future__ import annotations

from pathlib import Path

from anima import checkpoint
from anima.checkpoint import load_checkpoint, load_run_payload, save_checkpoint
from anima.config import config_from_dict, saved_config
from anima.errors import CheckpointError
from anima.imitate.config import ImitateConfig, portable_clip, resolve_clip
from anima.paths import MOCAP_ASSETS, PRETRAINED
from anima.rl import GaussianMLPPolicy
from anima.rl.ppo import policy_from_payload

SHIPPED = PRETRAINED / "imitate"
CONFIG_FILE = "imitate.yaml"
CHECKPOINT_FILE = "checkpoint.pt"
EXPORT_FORMAT = "anima.imitate.policy/1"


def shipped_names() -> list[str]:
    return checkpoint.shipped_names(SHIPPED)


def load_run(run: str | Path) -> tuple[ImitateConfig, GaussianMLPPolicy, dict]:
    """(config, policy, training state) of a run directory, a checkpoint file or a shipped name."""
    payload, source = load_run_payload(run, CHECKPOINT_FILE, SHIPPED)
    cfg_dict = payload.get("imitate") or payload.get("extra", {}).get("imitate")
    if source == "dir":
        cfg_dict = saved_config(Path(run) / CONFIG_FILE) or cfg_dict
    if not cfg_dict or payload.get("policy_kwargs") is None:
        raise CheckpointError(f"{run}: not an imitation checkpoint")
    return config_from_dict(ImitateConfig, cfg_dict), policy_from_payload(payload, run), payload.get("state", {})


def _shipped_copy(clip: str) -> str:
    """The clip (or skeleton) file as an ``anima-assets:`` name when anima ships a byte-identical copy, so
    that a shipped policy works without the dataset it was trained on."""
    path = Path(resolve_clip(clip))
    copy = MOCAP_ASSETS / path.name
    if path.is_file() and copy.is_file() and copy.read_bytes() == path.read_bytes():
        return portable_clip(str(copy))
    return clip


def export_policy(run: str | Path, out: str | Path) -> Path:
    """A small shippable file (policy weights + normalizer + config, no optimizer) from a run."""
    run = Path(run)
    payload = load_checkpoint(run / CHECKPOINT_FILE)
    cfg = dict(saved_config(run / CONFIG_FILE) or payload["extra"]["imitate"])
    cfg["clip"] = _shipped_copy(cfg["clip"])
    if cfg.get("skeleton"):
        cfg["skeleton"] = _shipped_copy(cfg["skeleton"])
    slim = {"format": EXPORT_FORMAT, "imitate": cfg, "policy": payload["policy"],
            "policy_kwargs": payload["policy_kwargs"], "state": payload["state"]}
    save_checkpoint(out, slim)
    return Path(out)
