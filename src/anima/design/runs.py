"""Finding a trained design and its controller: a run directory, a shipped file, or an env name.

``load_run(run) -> LoadedRun(cfg, policy, design, info)``:

- a run directory of ``anima design train`` (Transform2Act / no-GNN: ``checkpoint.pt``; random search: the
  best member's checkpoint and design);
- a ``.pt`` file written by :func:`ship` (the shipped pretrained format);
- an env name (``locomotion-2d``, ...): the shipped ``assets/pretrained/design/<env>.pt``.

:func:`ship` writes the compact file: design config, policy constructor arguments and weights, the final
design (JSON of the graph), and the run's summary (< 2 MB).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.config import config_from_dict, config_to_dict
from anima.design.config import DesignConfig
from anima.design.envs import env_names
from anima.design.graph import Design
from anima.errors import CheckpointError
from anima.paths import PRETRAINED

SHIPPED_FORMAT = "anima.design.pretrained/1"
SHIPPED_DIR = PRETRAINED / "design"


@dataclass
class LoadedRun:
    cfg: DesignConfig
    policy: Any
    design: Design
    info: dict[str, Any]


def _policy_from(kwargs: dict[str, Any], state: dict[str, Any]):
    from anima.design.policy import Transform2ActPolicy

    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    policy = Transform2ActPolicy(**kw)
    policy.load_state_dict({k: v.float() if hasattr(v, "float") else v for k, v in state.items()})
    policy.eval()
    return policy


def load_run(run: str | Path) -> LoadedRun:
    """See the module docstring."""
    from anima.design.train import read_run_config

    path = Path(run)
    if not path.exists() and str(run) in env_names():
        path = SHIPPED_DIR / f"{run}.pt"
        if not path.is_file():
            raise FileNotFoundError(f"no shipped design for {run!r} ({path})")
    if path.is_file():
        payload = load_checkpoint(path)
        if payload.get("format") != SHIPPED_FORMAT:
            raise CheckpointError(f"{path}: not a shipped design file ({payload.get('format')!r})")
        cfg = config_from_dict(DesignConfig, payload["config"])
        return LoadedRun(cfg, _policy_from(payload["policy_kwargs"], payload["policy"]),
                         Design.from_dict(payload["design"]), payload.get("info", {}))
    if not path.is_dir():
        raise FileNotFoundError(f"{run}: not a run directory, a shipped file or an env ({env_names()})")
    cfg = read_run_config(path)
    info = json.loads((path / "summary.json").read_text()) if (path / "summary.json").is_file() else {}
    ckpt_dir = path / f"member{info['best_member']}" if cfg.method == "random-search" and info else path
    payload = load_checkpoint(ckpt_dir / "checkpoint.pt")
    policy = _make_loaded(cfg, payload["policy"])
    if (path / "final_design.json").is_file():
        design = Design.load_json(path / "final_design.json")
    else:  # a run stopped before its end: derive the design now
        from anima.design.train import final_design

        design = final_design(policy, cfg)
    info = {**info, "iteration": payload["state"]["iteration"], "env_steps": payload["state"]["env_steps"],
            "train_minutes": round(payload["state"]["elapsed_s"] / 60, 2)}
    return LoadedRun(cfg, policy, design, info)


def _make_loaded(cfg: DesignConfig, state: dict[str, Any]):
    from anima.design.train import make_policy

    policy = make_policy(cfg)
    policy.load_state_dict(state)
    policy.eval()
    return policy


def ship(run: str | Path, out: str | Path, half: bool = True) -> Path:
    """Write the compact pretrained file of ``run`` (weights as float16 when ``half``)."""
    loaded = load_run(run)
    state = {k: (v.half() if half and v.is_floating_point() and "norm" not in k else v)
             for k, v in loaded.policy.state_dict().items() if hasattr(v, "is_floating_point")}
    extra = {k: v for k, v in loaded.policy.state_dict().items() if not hasattr(v, "is_floating_point")}
    payload = {"format": SHIPPED_FORMAT, "config": config_to_dict(loaded.cfg),
               "policy_kwargs": loaded.policy.kwargs, "policy": {**state, **extra},
               "design": loaded.design.to_dict(), "info": loaded.info}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, payload)
    return out
