"""Train an imitation policy with PPO on batched imitation envs (one batch of worlds per core)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

from anima.config import config_to_dict
from anima.imitate.config import ImitateConfig
from anima.imitate.runs import save_run_config
from anima.rl import train
from anima.rl.ppo import TrainResult
from anima.rl.rollout import BatchedEnvFn
from anima.sim.imitation import ImitationConfig, ImitationVecEnv


def env_factory(env_cfg: ImitationConfig) -> BatchedEnvFn:
    return BatchedEnvFn(functools.partial(ImitationVecEnv, env_cfg))


def train_imitation(cfg: ImitateConfig, run: str | Path, resume: bool = False,
                    progress_fn: Callable[[int, dict], object] | None = None) -> TrainResult:
    """Train until ``cfg.iterations`` or ``cfg.minutes``; checkpoints land in ``run`` and ``resume``
    continues from the last one. The env config is validated (clip parsed, model built) before PPO
    starts any worker."""
    run = Path(run)
    env_cfg = cfg.env_config()
    ImitationVecEnv(env_cfg, 1)  # fail fast on a bad clip, before any worker or file exists
    save_run_config(run, cfg)
    return train(cfg.ppo_config(), env_factory(env_cfg), run_dir=run, resume=resume, progress_fn=progress_fn,
                 extra_state={"imitate": config_to_dict(cfg)})
