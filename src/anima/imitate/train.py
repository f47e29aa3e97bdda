"""Train an imitation policy with PPO on batched imitation envs (one batch of worlds per core)."""

from __future__ import annotations

import csv
import functools
from collections.abc import Callable
from pathlib import Path

from anima.atomic import atomic_write_text
from anima.config import config_to_dict, save_config
from anima.imitate.config import ImitateConfig
from anima.imitate.evaluate import run_episode
from anima.imitate.runs import CONFIG_FILE
from anima.metrics.imitation import imitation_success, mpjpe_global_mm, mpjpe_mm
from anima.rl import PPOTrainer
from anima.rl.ppo import TrainResult
from anima.rl.rollout import BatchedEnvFn
from anima.sim.imitation import ImitationConfig, ImitationEnv, ImitationVecEnv


def env_factory(env_cfg: ImitationConfig) -> BatchedEnvFn:
    return BatchedEnvFn(functools.partial(ImitationVecEnv, env_cfg))


EVAL_FILE = "eval.csv"
EVAL_COLUMNS = ("iteration", "env_steps", "time_s", "success", "mpjpe_mm", "mpjpe_global_mm", "frames")


def train_imitation(cfg: ImitateConfig, run: str | Path, resume: bool = False,
                    progress_fn: Callable[[int, dict], object] | None = None, eval_every: int = 10) -> TrainResult:
    """Train until ``cfg.iterations`` or ``cfg.minutes``; checkpoints land in ``run`` and ``resume``
    continues from the last one. The env config is validated (clip parsed, model built) before PPO
    starts any worker.

    Every ``eval_every`` iterations (0 = never) the current policy tracks the clip once from its first
    frame with its mean action, and a row goes to ``run/eval.csv`` (success, MPJPE, training time): the
    learning curve in the metric that matters, and the time-to-success of the run.
    """
    run = Path(run)
    env_cfg = cfg.env_config()
    eval_env = ImitationEnv(env_cfg)  # fails fast on a bad clip, before any worker or file exists
    save_config(run / CONFIG_FILE, cfg)
    trainer = PPOTrainer(cfg.ppo_config(), env_factory(env_cfg), run_dir=run, resume=resume,
                         extra_state={"imitate": config_to_dict(cfg)})

    def progress(iteration: int, metrics: dict) -> object:
        if eval_every and iteration % eval_every == 0:
            _append_eval(run / EVAL_FILE, iteration, metrics, run_episode(trainer.policy, eval_env))
        return progress_fn(iteration, metrics) if progress_fn is not None else None

    trainer.progress_fn = progress
    return trainer.train()


def _append_eval(path: Path, iteration: int, metrics: dict, episode) -> None:
    success = imitation_success(episode.sim_positions, episode.ref_positions, episode.fell, episode.expected_frames)
    row = (iteration, int(metrics["env_steps"]), round(metrics["time_s"], 2), int(success),
           round(mpjpe_mm(episode.sim_positions, episode.ref_positions), 2),
           round(mpjpe_global_mm(episode.sim_positions, episode.ref_positions), 2), len(episode.sim_positions))
    lines = path.read_text().splitlines() if path.is_file() else [",".join(EVAL_COLUMNS)]
    # a resumed run re-evaluates iterations after its last checkpoint: keep one row per iteration
    lines = [ln for ln in lines if not ln.split(",")[0].isdigit() or int(ln.split(",")[0]) < iteration]
    atomic_write_text(path, "\n".join([*lines, ",".join(map(str, row))]) + "\n")


def time_to_success(run: str | Path, max_mpjpe_mm: float = 50.0) -> dict | None:
    """The first evaluation row of a run that tracked the whole clip within ``max_mpjpe_mm``."""
    path = Path(run) / EVAL_FILE
    if not path.is_file():
        return None
    with open(path) as f:
        for row in csv.DictReader(f):
            if int(row["success"]) and float(row["mpjpe_mm"]) <= max_mpjpe_mm:
                return {k: float(v) for k, v in row.items()}
    return None
