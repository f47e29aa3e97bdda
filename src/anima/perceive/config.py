"""The training config of ``anima perceive train`` (no heavy imports: ``anima --help`` stays fast)."""

from __future__ import annotations

import dataclasses

from anima.config import option
from anima.errors import ConfigError

DATASETS = ("humaneva",)
MODELS = ("kinematic", "tracked")
"""``kinematic``: KinPose; ``tracked``: KinPose followed by the universal tracker (:mod:`anima.perceive.tracked`)."""
INPUTS = ("clean", "noisy")
BODIES = ("cmu08", "uniform", "segments")
"""``--body``: the tracked humanoid as trained, or fitted to the estimate (:mod:`anima.perceive.body`)."""
BODY_LIMIT = 1.25
"""``--body-limit``: a fitted body's segment factors lie in ``[1 / limit, limit]``; picked on the validation
carve (the lowest tracked MPJPE, noisy input, of 1.25 and 2: docs/results/perceive.md, part 4)."""
TRACKED_SMOOTHING_S = 0.067
"""``--model tracked``'s smoothing of the estimate (s), picked on the validation carve (docs/results/perceive.md)."""
REFINE_SMOOTHING_S = 0.067
"""``--refine``'s smoothing of the keypoints the unit reads (s), picked on the validation carve (part 3)."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything ``anima perceive train --model kinematic`` needs (KinPose, :mod:`anima.perceive.lifter`)."""

    seed: int = option(0, "random seed (init, windows, corruption, virtual cameras)")
    minutes: float = option(20.0, "training CPU minutes (process time, so a busy machine does not shrink it)")
    max_steps: int | None = option(None, "also stop after this many steps (tests, fixed budgets)")
    steps_per_round: int = option(200, "optimizer steps between a validation check and a checkpoint")
    batch_size: int = option(64, "windows per step")
    outputs_per_window: int = option(16, "supervised output frames per window")
    lr: float = option(1e-3, "Adam learning rate")
    lr_decay: float = option(0.95, "learning rate factor per round")
    grad_clip: float = option(5.0, "gradient-norm clip")
    noisy_fraction: float = option(0.5, "fraction of training windows whose 2D input is corrupted")
    cmu_views: int = option(2, "virtual cameras per CMU training clip (0: HumanEva only)")
    cmu_fraction: float = option(0.3, "fraction of training windows drawn from the CMU virtual views")
    widths: tuple[int, ...] = option((3, 3, 3), "temporal convolution widths (receptive field = product)")
    channels: int = option(128, "convolution channels")
    dropout: float = option(0.25, "dropout")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if self.minutes <= 0 or self.steps_per_round < 1 or self.batch_size < 1 or self.outputs_per_window < 1:
            raise ConfigError("minutes > 0, steps_per_round >= 1, batch_size >= 1, outputs_per_window >= 1")
        if not (0 <= self.noisy_fraction <= 1 and 0 <= self.cmu_fraction < 1 and self.cmu_views >= 0):
            raise ConfigError("noisy_fraction in [0, 1], cmu_fraction in [0, 1), cmu_views >= 0")
        if not self.widths or any(w < 1 for w in self.widths):
            raise ConfigError(f"widths must be positive integers, got {self.widths}")


@dataclasses.dataclass(frozen=True)
class RefineConfig:
    """Everything ``anima perceive train-refine`` needs (the refinement unit, :mod:`anima.perceive.refine_train`)."""

    seed: int = option(0, "random seed (init, batches, training corruption)")
    minutes: float = option(10.0, "training CPU minutes (process time)")
    max_steps: int | None = option(None, "also stop after this many steps (tests, fixed budgets)")
    steps_per_round: int = option(100, "optimizer steps between a validation check and a checkpoint")
    batch_size: int = option(256, "frames per step")
    lr: float = option(1e-3, "Adam learning rate")
    lr_decay: float = option(0.95, "learning rate factor per round")
    grad_clip: float = option(1.0, "gradient-norm clip")
    hidden: int = option(256, "hidden units of the unit's MLP (two tanh layers)")
    iterations: int = option(5, "refinement iterations (shared weights)")
    angle_weight: float = option(0.1, "weight of the mean squared angle error (rad^2) beside the point error (m)")
    noisy_draws: int = option(2, "corrupted copies of every training view (beside its clean one)")
    smoothing_s: float = option(TRACKED_SMOOTHING_S, "smoothing of the estimate before IK (s), as --model tracked")
    synthetic_fraction: float = option(0.0, "fraction of each batch of self-consistent samples: an estimate's own "
                                            "pose perturbed, its exact keypoints, itself as the target")
    synthetic_angle_rad: float = option(0.1, "synthetic samples: Gaussian angle perturbation (rad)")
    synthetic_root_m: float = option(0.03, "synthetic samples: Gaussian root-position perturbation (m)")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if not 0 <= self.synthetic_fraction <= 1 or self.synthetic_angle_rad < 0 or self.synthetic_root_m < 0:
            raise ConfigError("synthetic_fraction in [0, 1], synthetic_angle_rad >= 0, synthetic_root_m >= 0")
        if self.minutes <= 0 or self.steps_per_round < 1 or self.batch_size < 1 or self.hidden < 1:
            raise ConfigError("minutes > 0, steps_per_round >= 1, batch_size >= 1, hidden >= 1")
        if self.iterations < 1 or self.noisy_draws < 0 or self.angle_weight < 0 or self.smoothing_s < 0:
            raise ConfigError("iterations >= 1, noisy_draws >= 0, angle_weight >= 0, smoothing_s >= 0")
