"""Finding a trained design and its controller: a run directory, a shipped/exported file, or an env name.

``load_run(run, method) -> LoadedRun(cfg, policy, design, info)``:

- a run directory of ``anima design train`` (Transform2Act / no-GNN: ``checkpoint.pt``, the full policy;
  random search: the best member's checkpoint and design);
- a ``.pt`` file written by :func:`ship` (the shipped pretrained format, also what ``anima design export
  --controller`` writes): the design and its controller only (:class:`~anima.design.policy.ExecutionPolicy`
  with the joint-specialised rows of the design's joints, float16), well under 2 MB;
- an env name (``locomotion-2d``, ...): the shipped ``assets/pretrained/design/<method>/<env>.pt``.

``policy.act(obs, generator, deterministic)`` drives the design's execution stage in every case.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.config import config_from_dict, config_to_dict
from anima.design.config import METHODS, DesignConfig
from anima.design.envs import env_names
from anima.design.graph import Design
from anima.errors import CheckpointError, ConfigError
from anima.paths import PRETRAINED

SHIPPED_FORMAT = "anima.design.pretrained/2"
SHIPPED_DIR = PRETRAINED / "design"


@dataclass
class LoadedRun:
    cfg: DesignConfig
    policy: Any
    design: Design
    info: dict[str, Any]


def shipped_path(env: str, method: str = "transform2act") -> Path:
    """Where the shipped design + controller of ``env`` trained by ``method`` lives."""
    if method not in METHODS:
        raise ConfigError(f"method must be one of {list(METHODS)} (got {method!r})")
    return SHIPPED_DIR / method / f"{env}.pt"


def load_run(run: str | Path, method: str = "transform2act") -> LoadedRun:
    """See the module docstring (``method`` picks the shipped file when ``run`` is an env name)."""
    from anima.design.train import read_run_config

    path = Path(run)
    if not path.exists() and str(run) in env_names():
        path = shipped_path(str(run), method)
        if not path.is_file():
            raise FileNotFoundError(f"no shipped {method} design for {run!r} ({path})")
    if path.is_file():
        return _load_shipped(path)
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
    # the summary (random search: over all members) wins over the checkpoint (random search: one member)
    info = {"iteration": payload["state"]["iteration"], "env_steps": payload["state"]["env_steps"],
            "train_minutes": round(payload["state"]["elapsed_s"] / 60, 2), **info}
    return LoadedRun(cfg, policy, design, info)


def _load_shipped(path: Path) -> LoadedRun:
    from anima.design.policy import ExecutionPolicy

    payload = load_checkpoint(path)
    if payload.get("format") != SHIPPED_FORMAT:
        raise CheckpointError(f"{path}: not a shipped design file ({payload.get('format')!r})")
    try:
        cfg = config_from_dict(DesignConfig, payload["config"])
        controller = ExecutionPolicy.from_compact(payload["controller"])
        design = Design.from_dict(payload["design"], source=path)
    except (KeyError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: damaged shipped design file ({exc})") from exc
    return LoadedRun(cfg, controller, design, payload.get("info", {}))


def _make_loaded(cfg: DesignConfig, state: dict[str, Any]):
    from anima.design.train import make_policy

    policy = make_policy(cfg)
    policy.load_state_dict(state)
    policy.eval()
    return policy


def controller_of(policy: Any) -> Any:
    """The execution sub-policy of a full policy (a shipped controller is its own)."""
    return getattr(policy, "control", policy)


def ship(run: str | Path, out: str | Path, method: str = "transform2act", half: bool = True) -> Path:
    """Write the compact pretrained file of ``run``: design, config, controller (the design's joints only)."""
    loaded = load_run(run, method)
    controller = controller_of(loaded.policy)
    payload = {"format": SHIPPED_FORMAT, "config": config_to_dict(loaded.cfg),
               "controller": controller.compact_state(loaded.design.codes().tolist(), half=half),
               "design": loaded.design.to_dict(), "info": loaded.info}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, payload)
    return out
