"""Train the tracker: PPO on the tracking env over a whole motion library, with hard-negative sampling."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

from anima.config import config_to_dict, save_config
from anima.rl import PPOTrainer
from anima.rl.ppo import TrainResult
from anima.rl.rollout import BatchedEnvFn
from anima.sim.imitation import ImitationVecEnv
from anima.track.config import TrackConfig
from anima.track.library import Library, load_library
from anima.track.runs import CONFIG_FILE
from anima.track.sampling import HardNegativeSampler


def load_training_library(cfg: TrackConfig) -> Library:
    return load_library(cfg.clips, cfg.humanoid, cfg.env_config().policy_hz, cfg.cache_dir or None, cfg.strict,
                        cfg.skeleton or None)


def train_tracker(cfg: TrackConfig, run: str | Path, resume: bool = False,
                  progress_fn: Callable[[int, dict], object] | None = None) -> TrainResult:
    """Train until ``cfg.iterations`` or ``cfg.minutes``; checkpoints (policy, optimizer, normalizer and
    hard-negative state) land in ``run`` and ``resume`` continues from the last one exactly."""
    run = Path(run)
    library = load_training_library(cfg)
    env_cfg = cfg.env_config()
    probe = ImitationVecEnv(env_cfg, 1, library.motions)  # fails fast, before any worker or file exists
    save_config(run / CONFIG_FILE, cfg)
    env_fn = BatchedEnvFn(functools.partial(ImitationVecEnv, env_cfg, motions=library.motions))
    extra = {"track": config_to_dict(cfg), "library": [str(p) for p in library.paths]}
    trainer = PPOTrainer(cfg.ppo_config(), env_fn, run_dir=run, resume=resume, progress_fn=progress_fn,
                         extra_state=extra)
    lengths = probe.segment_last - probe.segment_first + 1
    trainer.sampler.learner = HardNegativeSampler(lengths, cfg.hard_negative_rate, cfg.hard_negative_floor,
                                                  store=trainer.extra_state)
    return trainer.train()
