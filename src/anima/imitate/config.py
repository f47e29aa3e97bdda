"""The imitation run's config: which clip and humanoid, which residual forces, and how PPO trains.

PPO defaults here are the fast profile that fits a 2-core CPU (8k steps per iteration, 5 epochs of
512-sample minibatches, policy lr 2e-4), not the thesis code's (50k steps, 10 epochs of 2048, lr 5e-5,
2000 iterations on 20 cores); pass the thesis values as flags or YAML to reproduce that setting.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from anima.config import option
from anima.errors import ConfigError
from anima.paths import ASSETS
from anima.rl import PPOConfig
from anima.sim.imitation import DEFAULT_CLIP, RFC_MODES, ImitationConfig
from anima.sim.rewards import RewardConfig

ASSET_PREFIX = "anima-assets:"  # clips shipped with anima, portable across installs



def resolve_clip(clip: str) -> str:
    """A clip path; ``anima-assets:mocap/02_01.amc`` names a file shipped in anima's assets."""
    return str(ASSETS / clip[len(ASSET_PREFIX):]) if clip.startswith(ASSET_PREFIX) else clip


def portable_clip(clip: str) -> str:
    """The inverse of :func:`resolve_clip` for files inside the assets folder."""
    try:
        return ASSET_PREFIX + Path(clip).resolve().relative_to(ASSETS.resolve()).as_posix()
    except ValueError:
        return clip


@dataclass(frozen=True)
class ImitateConfig:
    clip: str = option(portable_clip(DEFAULT_CLIP), "motion clip to imitate")
    skeleton: str = option("", "skeleton file for an AMC clip (default: next to it, else CMU subject 08)")
    humanoid: str = option("auto", "humanoid preset (auto: cmu08 for CMU ASF/AMC clips, else one built from the "
                                   "clip's own skeleton)")
    source_fps: float = option(0.0, "capture rate of the clip file (0 = the reader's default)")
    rfc: str = option("implicit", "residual forces: none, implicit or explicit")
    residual_force_scale: float = option(100.0, "newtons per unit of residual action")
    residual_limit: float = option(1.0, "bound of each residual action (units of residual_force_scale)")
    stable_pd: bool = option(False, "stable PD (Python, per substep) instead of MuJoCo's implicit PD")
    physics: str = option("c", "physics backend: c (MuJoCo C) or warp (MuJoCo Warp, pip install 'anima[warp]')")
    start_frame: int = option(0, "first clip frame used (source rate)")
    end_frame: int = option(0, "one past the last clip frame used (0 = end)")
    seed: int = option(0, "random seed")
    iterations: int = option(1000, "PPO iterations (upper bound when --minutes is set)")
    minutes: float = option(0.0, "wall-clock budget (0 = run all iterations)")
    steps_per_iteration: int = option(8192, "policy steps collected per iteration")
    num_workers: int = option(0, "rollout processes (0 = one per core)")
    backend: str = option("process", "rollout workers: process (this machine) or ray (Ray actors, anima[ray])")
    address: str = option("", "Ray cluster address for --backend ray (empty: start a local Ray instance)")
    envs_per_worker: int = option(16, "worlds simulated together (batched features) by each worker")
    epochs: int = option(5, "PPO epochs per iteration")
    minibatch_size: int = option(512, "PPO minibatch")
    policy_lr: float = option(2e-4, "policy learning rate")
    value_lr: float = option(3e-4, "value learning rate")
    log_std: float = option(-2.3, "fixed log standard deviation of the Gaussian policy")
    gamma: float = option(0.95, "discount")
    gae_lambda: float = option(0.95, "GAE lambda")
    torch_threads: int = option(0, "threads for the PPO update (0 = all cores)")
    update_precision: str = option("float32", "PPO update matmuls: float32 or bfloat16 (~2x faster on AMX CPUs)")
    checkpoint_every: int = option(5, "iterations between checkpoints")
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        if self.rfc not in RFC_MODES:
            raise ConfigError(f"ImitateConfig: rfc must be one of {RFC_MODES}, not {self.rfc!r}")
        if not Path(resolve_clip(self.clip)).is_file():
            raise ConfigError(f"ImitateConfig: clip not found: {self.clip}")

    def env_config(self) -> ImitationConfig:
        return ImitationConfig(clip=resolve_clip(self.clip), skeleton=resolve_clip(self.skeleton) if self.skeleton
                               else "", humanoid=self.humanoid,
                               source_fps=self.source_fps,
                               rfc=self.rfc, residual_force_scale=self.residual_force_scale,
                               residual_limit=self.residual_limit, physics=self.physics,
                               stable_pd=self.stable_pd, start_frame=self.start_frame, end_frame=self.end_frame,
                               reward=self.reward)

    def ppo_config(self) -> PPOConfig:
        names = {f.name for f in dataclasses.fields(PPOConfig)}
        shared = {k: v for k, v in dataclasses.asdict(self).items() if k in names and k != "clip"}  # clip: a path here
        return PPOConfig(**shared)
