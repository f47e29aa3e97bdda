"""The tracker run's config: which clips, which humanoid, the tracking env and how PPO trains.

PPO defaults are the 2-core CPU profile of ``anima imitate`` (8k steps per iteration, 5 epochs of 512,
policy lr 2e-4) with a wider network for the ~1,200-number tracking observation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from anima.config import option
from anima.errors import ConfigError
from anima.humanoid import PRESETS
from anima.rl import PPOConfig
from anima.sim.imitation import PHYSICS_BACKENDS, RFC_MODES, ImitationConfig
from anima.sim.rewards import RewardConfig


@dataclass(frozen=True)
class TrackConfig:
    clips: tuple[str, ...] = option((), "training clips: files, folders, globs or list files (comma-separated)")
    skeleton: str = option("", "ASF for AMC clips (default: the one beside each clip)")
    humanoid: str = option("cmu08", "humanoid preset every clip is retargeted onto")
    cache_dir: str = option("", "library cache folder (default: ~/.cache/anima/track)")
    strict: bool = option(False, "a clip that fails to load is an error instead of a skipped warning")
    rfc: str = option("implicit", "residual forces: implicit or none (explicit works too)")
    residual_force_scale: float = option(100.0, "newtons per unit of residual action")
    physics: str = option("c", "physics backend: c (MuJoCo C) or warp (MuJoCo Warp, pip install 'anima[warp]'; "
                               "with --num-workers 1: the rollout stays on Warp's device)")
    future_frames: tuple[int, ...] = option((1, 2, 4, 8, 15), "reference frames ahead in the observation (steps)")
    segment_seconds: float = option(2.0, "start-frame sampling segments (s) weighted by hard-negative sampling")
    hard_negative_rate: float = option(0.2, "step of each segment's failure estimate toward its last iteration's")
    hard_negative_floor: float = option(0.05, "sampling weight of a segment that never fails, relative to 1")
    seed: int = option(0, "random seed")
    iterations: int = option(1_000_000, "PPO iterations (upper bound when --minutes is set)")
    minutes: float = option(0.0, "wall-clock budget (0 = run all iterations)")
    steps_per_iteration: int = option(8192, "policy steps collected per iteration")
    num_workers: int = option(0, "rollout processes (0 = one per core)")
    envs_per_worker: int = option(16, "worlds simulated together by each worker")
    backend: str = option("process", "rollout workers: process (this machine) or ray (Ray actors, anima[ray])")
    address: str = option("", "Ray cluster address for --backend ray (empty: start a local Ray instance)")
    epochs: int = option(5, "PPO epochs per iteration")
    minibatch_size: int = option(512, "PPO minibatch")
    policy_lr: float = option(2e-4, "policy learning rate")
    value_lr: float = option(3e-4, "value learning rate")
    log_std: float = option(-2.3, "fixed log standard deviation of the Gaussian policy")
    hidden: tuple[int, ...] = option((1024, 512), "policy MLP hidden sizes")
    value_hidden: tuple[int, ...] = option((1024, 512), "value MLP hidden sizes")
    gamma: float = option(0.95, "discount")
    gae_lambda: float = option(0.95, "GAE lambda")
    torch_threads: int = option(0, "threads for the PPO update (0 = all cores)")
    update_precision: str = option("float32", "PPO update matmuls: float32 or bfloat16 (~2x faster on AMX CPUs)")
    checkpoint_every: int = option(5, "iterations between checkpoints")
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        problems = []
        if self.rfc not in RFC_MODES:
            problems.append(f"rfc must be one of {RFC_MODES}, not {self.rfc!r}")
        if self.physics not in PHYSICS_BACKENDS:
            problems.append(f"physics must be one of {PHYSICS_BACKENDS}, not {self.physics!r}")
        if self.humanoid not in PRESETS:
            problems.append(f"humanoid must be a preset {sorted(PRESETS)} (every clip is retargeted onto it)")
        if not 0 < self.hard_negative_rate <= 1 or self.hard_negative_floor <= 0:
            problems.append("hard_negative_rate must be in (0, 1] and hard_negative_floor > 0")
        if problems:
            raise ConfigError("TrackConfig: " + "; ".join(problems))

    def env_config(self) -> ImitationConfig:
        return ImitationConfig(humanoid=self.humanoid, rfc=self.rfc, residual_force_scale=self.residual_force_scale,
                               physics=self.physics, observation="tracking", phase_obs=False,
                               future_frames=self.future_frames, segment_seconds=self.segment_seconds,
                               reward=self.reward)

    def ppo_config(self) -> PPOConfig:
        names = {f.name for f in dataclasses.fields(PPOConfig)}
        return PPOConfig(**{k: v for k, v in dataclasses.asdict(self).items() if k in names})
