"""Training: Transform2Act (and its no-GNN ablation) and the random-graph-search baseline, on ``anima.rl``.

``train_design(cfg, run_dir, resume, progress_fn)``:

- ``transform2act`` / ``no-gnn``: one :class:`~anima.design.policy.Transform2ActPolicy` trained with the shared
  PPO (``anima.rl.train``) on :class:`~anima.design.envs.DesignEnv` episodes (5 skeleton steps, 1 attribute
  step, execution), every batch mixing stages, designs and graph sizes. Writes ``run_dir/checkpoint.pt``,
  ``progress.csv``, ``config.yaml`` (PPO) and ``design.yaml`` (this config); at the end the final design
  (argmax edits, mean attribute change from D_0) as ``final_design.json`` / ``final_design.xml``.
- ``random-search``: ``population`` random designs (5 random valid edits from D_0, then uniformly random
  attributes), each with its own policy trained on that fixed design with the same PPO, for
  ``iterations / population`` iterations (or ``minutes / population``) each, in ``run_dir/member<k>/``; the
  final design is the member with the best return over its last 3 iterations.

``--resume`` continues from the checkpoints; a changed design config (other than run length, workers,
threads and checkpoint interval) is refused with ConfigError.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from anima.config import config_from_dict, config_to_dict
from anima.design.config import DesignConfig
from anima.design.envs import EXECUTION, DesignEnv, get_spec
from anima.design.graph import Design, random_design
from anima.errors import ConfigError

RESUMABLE = ("iterations", "minutes", "num_workers", "torch_threads", "checkpoint_every")


def env_fn(cfg: DesignConfig, fixed_design: Design | None = None) -> Callable[[], DesignEnv]:
    """A picklable factory of the run's env (optionally on a fixed design)."""
    return partial(DesignEnv, env=cfg.env, skeleton_steps=cfg.skeleton_steps, attribute_steps=cfg.attribute_steps,
                   fixed_design=None if fixed_design is None else fixed_design.to_dict(),
                   max_exec_steps=cfg.max_exec_steps)


def make_policy(cfg: DesignConfig):
    from anima.design.policy import policy_for

    return policy_for(get_spec(cfg.env), **cfg.policy_kwargs())


def final_design(policy: Any, cfg: DesignConfig, seed: int = 0) -> Design:
    """The design after the transform stages with the most likely actions (argmax edits, mean changes)."""
    env = DesignEnv(cfg.env, cfg.skeleton_steps, cfg.attribute_steps, max_exec_steps=cfg.max_exec_steps,
                    reset_noise=0.0)
    obs, _ = env.reset(seed=seed)
    while obs["stage"] != EXECUTION:
        actions, _ = policy.act([obs], deterministic=True)
        obs, *_ = env.step(actions[0])
    return env.design


def evaluate_design(policy: Any, cfg: DesignConfig, design: Design, episodes: int = 5, seed: int = 0
                    ) -> dict[str, float]:
    """Mean episode return (execution reward) and distance of ``design`` under the deterministic controller."""
    env = DesignEnv(cfg.env, fixed_design=design.to_dict(), max_exec_steps=cfg.max_exec_steps)
    returns, dists, lengths = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, steps, info = 0.0, 0, {}
        while True:
            actions, _ = policy.act([obs], deterministic=True)
            obs, r, term, trunc, info = env.step(actions[0])
            total += r
            steps += 1
            if term or trunc:
                break
        returns.append(total)
        dists.append(float(info.get("x", 0.0)))
        lengths.append(steps)
    return {"reward": float(np.mean(returns)), "reward_std": float(np.std(returns)),
            "distance_m": float(np.mean(dists)), "episode_length": float(np.mean(lengths))}


def _check_resume(run_dir: Path, cfg: DesignConfig) -> None:
    path = run_dir / "design.yaml"
    if not path.is_file():
        return
    saved = yaml.safe_load(path.read_text()) or {}
    now = config_to_dict(cfg)
    changed = sorted(k for k in now if k not in RESUMABLE and saved.get(k) != now[k])
    if changed:
        diffs = ", ".join(f"{k}: {saved.get(k)!r} -> {now[k]!r}" for k in changed)
        raise ConfigError(f"cannot resume {run_dir} with a different design config ({diffs})")


def read_run_config(run_dir: Path) -> DesignConfig:
    path = Path(run_dir) / "design.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no design.yaml (not a design run)")
    return config_from_dict(DesignConfig, yaml.safe_load(path.read_text()) or {})


def _write_final(run_dir: Path, cfg: DesignConfig, design: Design, extra: dict[str, Any]) -> None:
    from anima.atomic import atomic_write_text
    from anima.design.build import design_xml

    design.save_json(run_dir / "final_design.json")
    atomic_write_text(run_dir / "final_design.xml", design_xml(design, get_spec(cfg.env).world))
    atomic_write_text(run_dir / "summary.json", json.dumps({**design.summary(), **extra}, indent=1) + "\n")


def train_design(cfg: DesignConfig, run_dir: str | Path, resume: bool = False,
                 progress_fn: Callable[[int, dict], Any] | None = None) -> dict[str, Any]:
    """Train ``cfg.method`` into ``run_dir``; returns the summary (also written to ``summary.json``)."""
    from anima.atomic import atomic_write_text

    run_dir = Path(run_dir)
    if resume:
        _check_resume(run_dir, cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run_dir / "design.yaml", yaml.safe_dump(config_to_dict(cfg), sort_keys=False))
    if cfg.method == "random-search":
        return _train_random_search(cfg, run_dir, resume, progress_fn)
    from anima.rl import train

    policy = make_policy(cfg)
    result = train(cfg.ppo_config(), env_fn(cfg), policy=policy, run_dir=run_dir, resume=resume,
                   progress_fn=progress_fn, extra_state={"design_config": config_to_dict(cfg)})
    design = final_design(result.policy, cfg)
    summary = {"env": cfg.env, "method": cfg.method, "iterations": result.state.iteration,
               "env_steps": result.state.env_steps, "train_minutes": round(result.state.elapsed_s / 60, 2)}
    _write_final(run_dir, cfg, design, summary)
    return {**design.summary(), **summary}


def member_designs(cfg: DesignConfig) -> list[Design]:
    """The random-search population (deterministic in ``cfg.seed``)."""
    spec = get_spec(cfg.env)
    out = []
    for k in range(cfg.population):
        rng = np.random.default_rng([cfg.seed, k, 4242])
        out.append(random_design(spec.space, rng, cfg.skeleton_steps, start=spec.initial(spec.space)))
    return out


def _last_returns(run_dir: Path, n: int = 3) -> float:
    import csv

    path = run_dir / "progress.csv"
    if not path.is_file():
        return float("-inf")
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r.get("charts/episode_return") not in (None, "")]
    vals = [float(r["charts/episode_return"]) for r in rows[-n:]]
    return float(np.mean(vals)) if vals else float("-inf")


def _train_random_search(cfg: DesignConfig, run_dir: Path, resume: bool,
                         progress_fn: Callable[[int, dict], Any] | None) -> dict[str, Any]:
    from anima.rl import train

    designs = member_designs(cfg)
    its = max(1, cfg.iterations // cfg.population)
    mins = cfg.minutes / cfg.population
    steps, elapsed = 0, 0.0
    for k, design in enumerate(designs):
        member = run_dir / f"member{k}"
        member.mkdir(parents=True, exist_ok=True)
        design.save_json(member / "design.json")
        result = train(cfg.ppo_config(iterations=its, minutes=mins, seed=cfg.seed * 1000 + k),
                       env_fn(cfg, design), policy=make_policy(cfg), run_dir=member, resume=resume,
                       progress_fn=progress_fn, extra_state={"design_config": config_to_dict(cfg), "member": k})
        steps += result.state.env_steps
        elapsed += result.state.elapsed_s
    scores = [_last_returns(run_dir / f"member{k}") for k in range(cfg.population)]
    best = int(np.argmax(scores))
    summary = {"env": cfg.env, "method": cfg.method, "best_member": best, "member_returns": scores,
               "env_steps": steps, "train_minutes": round(elapsed / 60, 2)}
    _write_final(run_dir, cfg, designs[best], summary)
    return {**designs[best].summary(), **summary}
