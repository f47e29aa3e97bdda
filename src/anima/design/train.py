"""Training: Transform2Act (and its no-GNN ablation) and the random-graph-search baseline, on ``anima.rl``.

``train_design(cfg, run_dir, resume, progress_fn)``:

- ``transform2act`` / ``no-gnn``: one :class:`~anima.design.policy.Transform2ActPolicy` trained with the shared
  PPO (``anima.rl.PPOTrainer``) on :class:`~anima.design.envs.DesignEnv` episodes (5 skeleton steps, 1
  attribute step, execution), every batch mixing stages, designs and graph sizes. Writes
  ``run_dir/checkpoint.pt``, ``progress.csv``, ``config.yaml`` (PPO), ``design.yaml`` (this config),
  ``eval.csv`` and, at the end, the final design (argmax edits, mean attribute change from D_0) as
  ``final_design.json`` / ``final_design.xml`` and ``summary.json``.
- ``random-search`` (RGS, thesis ch. 3 baselines): ``population`` random designs (``skeleton_steps`` random
  valid edits from D_0, then uniformly random attributes), drawn from seeds of their own per env and member,
  each with its own policy trained on that fixed design by the same PPO for ``iterations // population``
  iterations (equal env steps in total), one after another in ``run_dir/member<k>/``; the final design is
  the member with the best last evaluation reward (mean control).

Periodic evaluation (``eval_every`` iterations and at the end; ``eval.csv``): the current final design (RGS:
the member's design) for ``eval_episodes`` episodes with mean controls and again with sampled controls:
reward and forward distance (m) of each, the curve the results plot.

``--resume`` continues from the checkpoints (an evaluation lost to a kill is redone at once); a changed
design config (other than run length, workers, threads, checkpoint interval) is refused with ConfigError.
"""

from __future__ import annotations

import csv
import json
import zlib
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.config import config_from_dict, config_to_dict, load_yaml, save_config, saved_config
from anima.design.config import DesignConfig
from anima.design.envs import EXECUTION, DesignEnv, get_spec
from anima.design.graph import Design, random_design
from anima.errors import ConfigError

RESUMABLE = ("iterations", "minutes", "num_workers", "torch_threads", "checkpoint_every")
EVAL_FIELDS = ("iteration", "env_steps", "reward_mean", "distance_mean", "reward_sampled", "distance_sampled",
               "num_joints")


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


def evaluate_design(policy: Any, cfg: DesignConfig, design: Design, episodes: int = 5, seed: int = 0,
                    sampled: bool = False) -> dict[str, float]:
    """Episode return (execution reward) and forward distance (m) of ``design`` under ``policy``'s
    controller: mean controls, or controls sampled from its Gaussian when ``sampled`` (seeded by ``seed``).
    Returns means and standard deviations over ``episodes`` episodes (resets seeded ``seed + k``)."""
    env = DesignEnv(cfg.env, fixed_design=design.to_dict(), max_exec_steps=cfg.max_exec_steps)
    generator = torch.Generator().manual_seed(int(seed))
    returns, dists, lengths = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, steps, info = 0.0, 0, {}
        while True:
            actions, _ = policy.act([obs], generator=generator, deterministic=not sampled)
            obs, r, term, trunc, info = env.step(actions[0])
            total += r
            steps += 1
            if term or trunc:
                break
        returns.append(total)
        dists.append(float(info.get("x", 0.0)))
        lengths.append(steps)
    return {"reward": float(np.mean(returns)), "reward_std": float(np.std(returns)),
            "distance_m": float(np.mean(dists)), "distance_std": float(np.std(dists)),
            "episode_length": float(np.mean(lengths)), "episodes": episodes,
            "control": "sampled" if sampled else "mean"}


# -- periodic evaluation ------------------------------------------------------------------------------------
def read_eval(run_dir: str | Path) -> list[dict[str, float]]:
    """The rows of ``run_dir/eval.csv`` (empty when there is none)."""
    path = Path(run_dir) / "eval.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _write_eval_row(run_dir: Path, row: dict[str, float]) -> None:
    """Append ``row``, dropping rows at or after its iteration (left by a run killed after them)."""
    from anima.atomic import atomic_write_text

    rows = [r for r in read_eval(run_dir) if r["iteration"] < row["iteration"]] + [row]
    lines = [",".join(EVAL_FIELDS)] + [",".join(f"{r[k]:.6g}" for k in EVAL_FIELDS) for r in rows]
    atomic_write_text(run_dir / "eval.csv", "\n".join(lines) + "\n")


def periodic_eval(policy: Any, cfg: DesignConfig, run_dir: Path, iteration: int, env_steps: int,
                  design: Design | None = None) -> dict[str, float]:
    """One ``eval.csv`` row: the current final design (or ``design``) with mean and with sampled controls."""
    was_training = policy.training
    policy.eval()
    design = design if design is not None else final_design(policy, cfg)
    seed = 100_000 + iteration
    mean = evaluate_design(policy, cfg, design, cfg.eval_episodes, seed)
    sampled = evaluate_design(policy, cfg, design, cfg.eval_episodes, seed, sampled=True)
    policy.train(was_training)
    row = {"iteration": float(iteration), "env_steps": float(env_steps), "reward_mean": mean["reward"],
           "distance_mean": mean["distance_m"], "reward_sampled": sampled["reward"],
           "distance_sampled": sampled["distance_m"], "num_joints": float(design.num_joints)}
    _write_eval_row(run_dir, row)
    return row


def _train_ppo(cfg: DesignConfig, run_dir: Path, resume: bool, progress_fn: Callable[[int, dict], Any] | None,
               ppo_cfg: Any, fixed: Design | None, extra: dict[str, Any]):
    """PPO on one env factory with periodic evaluation; returns the trainer's final state and policy."""
    from anima.rl import PPOTrainer

    trainer = PPOTrainer(ppo_cfg, env_fn(cfg, fixed), policy=make_policy(cfg), run_dir=run_dir, resume=resume,
                         progress_fn=None, extra_state={"design_config": config_to_dict(cfg), **extra})

    def evaluate_now() -> None:
        periodic_eval(trainer.policy, cfg, run_dir, trainer.state.iteration, trainer.state.env_steps, fixed)

    try:
        done_at = max((r["iteration"] for r in read_eval(run_dir)), default=-1.0)
        if 0 < trainer.state.iteration and done_at < trainer.state.iteration and trainer.done():
            evaluate_now()  # killed between the last checkpoint and its evaluation
        while not trainer.done():
            metrics = trainer.iterate()
            if trainer.state.iteration % cfg.eval_every == 0 or trainer.done():
                evaluate_now()
            if progress_fn is not None and progress_fn(trainer.state.iteration, metrics) is False:
                break
        trainer.save()
    finally:
        trainer.close()
    return trainer


def _check_resume(run_dir: Path, cfg: DesignConfig) -> None:
    saved = saved_config(run_dir / "design.yaml")
    if not saved:
        return
    now = config_to_dict(cfg)
    changed = sorted(k for k in now if k not in RESUMABLE and saved.get(k) != now[k])
    if changed:
        diffs = ", ".join(f"{k}: {saved.get(k)!r} -> {now[k]!r}" for k in changed)
        raise ConfigError(f"cannot resume {run_dir} with a different design config ({diffs})")


def read_run_config(run_dir: Path) -> DesignConfig:
    path = Path(run_dir) / "design.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no design.yaml (not a design run)")
    return config_from_dict(DesignConfig, load_yaml(path))


def _write_final(run_dir: Path, cfg: DesignConfig, design: Design, extra: dict[str, Any]) -> None:
    from anima.atomic import atomic_write_text
    from anima.design.build import design_xml

    design.save_json(run_dir / "final_design.json")
    atomic_write_text(run_dir / "final_design.xml", design_xml(design, get_spec(cfg.env).world))
    atomic_write_text(run_dir / "summary.json", json.dumps({**design.summary(), **extra}, indent=1) + "\n")


def train_design(cfg: DesignConfig, run_dir: str | Path, resume: bool = False,
                 progress_fn: Callable[[int, dict], Any] | None = None) -> dict[str, Any]:
    """Train ``cfg.method`` into ``run_dir``; returns the summary (also written to ``summary.json``)."""
    run_dir = Path(run_dir)
    if resume:
        _check_resume(run_dir, cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(run_dir / "design.yaml", cfg)
    if cfg.method == "random-search":
        return _train_random_search(cfg, run_dir, resume, progress_fn)
    trainer = _train_ppo(cfg, run_dir, resume, progress_fn, cfg.ppo_config(), None, {})
    design = final_design(trainer.policy, cfg)
    summary = {"env": cfg.env, "method": cfg.method, "iterations": trainer.state.iteration,
               "env_steps": trainer.state.env_steps, "train_minutes": round(trainer.state.elapsed_s / 60, 2)}
    _write_final(run_dir, cfg, design, summary)
    return {**design.summary(), **summary}


def member_seed(cfg: DesignConfig, member: int) -> int:
    """The seed of random-search member ``member``: its own for every (run seed, env, member)."""
    return int(np.random.SeedSequence([cfg.seed, zlib.crc32(cfg.env.encode()), member]).generate_state(1)[0])


def member_designs(cfg: DesignConfig) -> list[Design]:
    """The random-search population (deterministic in ``cfg.seed`` and ``cfg.env``)."""
    spec = get_spec(cfg.env)
    return [random_design(spec.space, np.random.default_rng(member_seed(cfg, k)), cfg.skeleton_steps,
                          start=spec.initial(spec.space)) for k in range(cfg.population)]


def _train_random_search(cfg: DesignConfig, run_dir: Path, resume: bool,
                         progress_fn: Callable[[int, dict], Any] | None) -> dict[str, Any]:
    if cfg.iterations < cfg.population and cfg.minutes == 0:
        raise ConfigError(f"random search needs iterations >= population ({cfg.iterations} < {cfg.population})")
    designs = member_designs(cfg)
    its = max(1, cfg.iterations // cfg.population)
    mins = cfg.minutes / cfg.population
    steps, elapsed, scores = 0, 0.0, []
    for k, design in enumerate(designs):
        member = run_dir / f"member{k}"
        member.mkdir(parents=True, exist_ok=True)
        design.save_json(member / "design.json")
        ppo = cfg.ppo_config(iterations=its, minutes=mins, seed=member_seed(cfg, k) % 2**31)
        trainer = _train_ppo(cfg, member, resume, progress_fn, ppo, design, {"member": k})
        steps += trainer.state.env_steps
        elapsed += trainer.state.elapsed_s
        scores.append(read_eval(member)[-1]["reward_mean"])
    best = int(np.argmax(scores))
    summary = {"env": cfg.env, "method": cfg.method, "best_member": best, "member_rewards": scores,
               "env_steps": steps, "train_minutes": round(elapsed / 60, 2)}
    _write_final(run_dir, cfg, designs[best], summary)
    return {**designs[best].summary(), **summary}
