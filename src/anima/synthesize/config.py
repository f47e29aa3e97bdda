"""Training configuration of the kinematic policy and the baselines (``anima synthesize train``)."""

from __future__ import annotations

import dataclasses

from anima.config import option
from anima.errors import ConfigError
from anima.synthesize.data import FUTURE, PROTOCOLS
from anima.synthesize.models import MODELS

RECOVERIES = ("mocap", "reference")  # what endless synthesis does after a fall (anima.synthesize.endless)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything ``anima synthesize train`` needs. The budget is CPU time of the training process."""

    protocol: str = option("mix", "mix | cross (which clips train, validate and test)")
    model: str = option("kappa", "kappa (the CVAE kinematic policy) | erd | aclstm")
    seed: int = option(0, "random seed (window sampling, init, latents)")
    minutes: float | None = option(None, "stop (after validating and checkpointing) after this many CPU minutes")
    steps: int = option(20000, "optimizer steps at most")
    batch_size: int = option(32, "windows per step")
    lr: float = option(1e-3, "Adam learning rate")
    grad_clip: float = option(1.0, "gradient-norm clip (the LSTMs diverge now and then without it)")
    hidden: int = option(128, "GRU/LSTM hidden size of kappa and erd (kappa's MLPs use it too)")
    nz: int = option(32, "kappa latent size n_z")
    beta_vae: float = option(0.5, "kappa KL weight (the loss sums squared errors of standardized features)")
    lambda_v: float = option(0.0, "kappa continuity weight on the first predicted frame")
    erd_layers: int = option(1, "erd LSTM layers")
    erd_noise: float = option(0.0, "erd: std of the Gaussian noise on its teacher-forced inputs (standardized units)")
    aclstm_layers: int = option(3, "aclstm LSTM layers (the original stacks 3)")
    aclstm_hidden: int = option(80, "aclstm LSTM hidden size")
    ac_truth: int = option(5, "aclstm schedule: ground-truth input frames per period")
    ac_self: int = option(5, "aclstm schedule: self-fed input frames per period")
    val_every: int = option(100, "steps between validation passes (each also checkpoints)")
    val_windows: int = option(128, "validation windows scored per pass (spread over the validation split)")
    val_samples: int = option(10, "samples per validation window (stochastic models)")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ConfigError(f"unknown protocol {self.protocol!r}; valid: {', '.join(PROTOCOLS)}")
        if self.model not in MODELS:
            raise ConfigError(f"unknown model {self.model!r}; valid: {', '.join(MODELS)}")
        for name in ("steps", "batch_size", "hidden", "nz", "erd_layers", "aclstm_layers", "aclstm_hidden",
                     "ac_truth", "val_every", "val_windows", "val_samples", "threads"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1")
        if self.ac_self < 0 or self.erd_noise < 0:
            raise ConfigError("ac_self and erd_noise must be >= 0")
        if self.minutes is not None and self.minutes <= 0:
            raise ConfigError("minutes must be positive")


@dataclasses.dataclass(frozen=True)
class SynthesisConfig:
    """Everything endless synthesis (``anima synthesize [RUN] --minutes M``) needs besides kappa's RUN."""

    minutes: float = option(1.0, "minutes of simulated motion (whole 2 s segments, rounded up)")
    seed: int = option(0, "seed of the start frame and of kappa's latents")
    protocol: str = option("mix", "whose shipped kappa (mix | cross) proposes the motion when no RUN is given")
    start: str = option("", "clip whose frames start it, at a seeded random frame ('': the shipped walk 02_01)")
    tracker: str = option("", "tracker run folder, checkpoint or shipped name ('': the protocol's shipped "
                              "fine-tuned tracker, else the universal tracker)")
    retries: int = option(0, "look ahead: re-propose a segment the tracker falls on up to this many times "
                             "(0: the plain dual loop)")
    recovery: str = option("mocap", "after a fall: 'mocap' restarts from a window of the start clip placed where "
                                    "the humanoid fell; 'reference' resets it onto kappa's reference (the "
                                    "thesis's loop, whose falls cascade)")
    width: int = option(480, "video width (px)")
    height: int = option(360, "video height (px)")

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ConfigError(f"unknown protocol {self.protocol!r}; valid: {', '.join(PROTOCOLS)}")
        if self.minutes <= 0:
            raise ConfigError("minutes must be positive")
        if self.retries < 0:
            raise ConfigError("retries must be >= 0")
        if self.recovery not in RECOVERIES:
            raise ConfigError(f"unknown recovery {self.recovery!r}; valid: {', '.join(RECOVERIES)}")
        if self.width < 16 or self.height < 16:
            raise ConfigError("width and height must be >= 16 px")


@dataclasses.dataclass(frozen=True)
class ControlConfig:
    """Everything ``anima synthesize train-control`` needs: the tracker fine-tuned in the dual-policy loop
    (:mod:`anima.synthesize.control`). The budget is CPU time of the training process."""

    protocol: str = option("mix", "mix | cross: whose kappa proposes and whose training clips start the episodes")
    tracker: str = option("tracker", "tracker to start from: shipped name, run folder or checkpoint")
    kappa: str = option("", "kappa run or checkpoint ('': the protocol's shipped kappa)")
    segments: int = option(5, "generated segments per episode (the thesis's n)")
    minutes: float | None = option(None, "stop (after validating and checkpointing) after this many CPU minutes")
    iterations: int = option(1_000_000, "PPO iterations at most")
    steps_per_iteration: int = option(4096, "policy steps collected per iteration")
    envs: int = option(8, "worlds simulated together (one process); steps_per_iteration / envs must exceed "
                          "segments * 60, as an episode never spans two iterations")
    epochs: int = option(5, "PPO epochs per iteration")
    minibatch_size: int = option(512, "PPO minibatch")
    policy_lr: float = option(2e-5, "policy learning rate (the shipped tracker trained at 2e-4; a fresh Adam at 1e-4 "
                                    "moved it by a mean approx-KL of 0.9 in the first iteration, at 2e-5 by 0.05)")
    value_lr: float = option(3e-4, "value learning rate (as the shipped tracker's)")
    val_every: int = option(4, "iterations between validations (each also checkpoints)")
    val_windows: int = option(16, "validation windows scored per validation (spread over the split)")
    val_samples: int = option(2, "kappa samples tracked per validation window")
    seed: int = option(0, "random seed (starts, latents, action noise)")

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ConfigError(f"unknown protocol {self.protocol!r}; valid: {', '.join(PROTOCOLS)}")
        for name in ("segments", "iterations", "steps_per_iteration", "envs", "epochs", "minibatch_size",
                     "val_every", "val_windows", "val_samples"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1")
        if self.policy_lr < 0 or self.value_lr < 0:
            raise ConfigError("learning rates must be >= 0")
        if self.steps_per_iteration // self.envs <= self.segments * FUTURE:
            raise ConfigError(f"steps_per_iteration / envs = {self.steps_per_iteration // self.envs} steps per world "
                              f"cannot hold one episode of {self.segments} segments ({self.segments * FUTURE} steps)")
        if self.minutes is not None and self.minutes <= 0:
            raise ConfigError("minutes must be positive")
