"""The configs of ``anima ego``: rendering the head-camera data and training PoseReg. No heavy imports."""

from __future__ import annotations

import dataclasses

from anima.config import option
from anima.errors import ConfigError
from anima.paths import PRETRAINED

TASKS = ("estimate", "forecast")
"""``--task`` values."""
METHODS = ("posereg", "erd", "aclstm")
"""``train --method`` values: posereg (estimate); erd, aclstm (forecast). The thesis's estimation and forecasting
policies (egopose) and vgail are not built."""
EVAL_BASELINES = ("mean-pose", "tracked", "hold")
"""Extra ``eval --method`` values: ``mean-pose`` predicts the training mean angles at every frame; ``tracked`` is
PoseReg's estimate followed by the universal tracker in physics, with the value-based fail-safe
(:mod:`anima.ego.tracked`); ``hold`` (forecast) holds PoseReg's estimate of the last observed frame."""
KAPPA = 0.6
"""The thesis's value-based fail-safe ratio (digest §7.2): reset when V(s) < KAPPA x the typical value."""
SHIPPED_FAILSAFE = PRETRAINED / "ego" / "failsafe.json"
"""The fail-safe calibration of the shipped PoseReg and tracker (``anima ego failsafe``)."""


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    """What ``anima ego render`` makes of a clip list (see :mod:`anima.ego.dataset`)."""

    size: int = option(64, "head-camera image size, pixels (square, 64-128)")
    chain: int = option(3, "clips of one subject chained into one unsegmented take")
    blend: int = option(10, "frames cross-faded at each seam between chained clips")
    max_clips: int | None = option(None, "use at most this many clips (a seeded random subset)")
    tail: float = option(0.0, "cut each take at (1 - tail) of its frames into OUT/train and OUT/test (0: no cut)")
    boxes: int = option(5, "textured boxes per scene")
    walls: int = option(2, "textured walls per scene")
    preview: bool = option(True, "also write per sequence an mp4 preview (frames beside flow) and the head-camera mp4")

    def __post_init__(self) -> None:
        if not 64 <= self.size <= 128:
            raise ConfigError(f"size {self.size}: the head camera renders 64 to 128 pixels")
        if self.chain < 1 or self.blend < 1 or not 0.0 <= self.tail < 1.0:
            raise ConfigError("chain >= 1, blend >= 1 and 0 <= tail < 1 are required")
        if self.max_clips is not None and self.max_clips < 1:
            raise ConfigError("max_clips must be >= 1")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything ``anima ego train --method posereg`` needs."""

    seed: int = option(0, "random seed (initialization, window sampling)")
    minutes: float = option(10.0, "training CPU minutes (process time, so a busy machine does not shrink it)")
    max_steps: int | None = option(None, "also stop after this many optimizer steps (tests, fixed budgets)")
    steps_per_round: int = option(50, "optimizer steps between a validation check and a checkpoint")
    val_every: int = option(5, "every n-th training sequence (sorted by name) is held out for validation")
    window: int = option(60, "training window, frames (2 s at 30 fps)")
    batch_size: int = option(8, "windows per step")
    lr: float = option(1e-3, "Adam learning rate")
    weight_decay: float = option(1e-5, "Adam weight decay")
    grad_clip: float = option(5.0, "gradient-norm clip")
    feature: int = option(128, "per-frame flow feature size (psi_t)")
    hidden: int = option(64, "LSTM hidden size per direction (phi_t = 2 * hidden)")
    pool: int = option(4, "the flow is averaged over pool x pool pixel blocks before the CNN (64 px -> 16)")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if self.minutes <= 0 or self.steps_per_round < 1 or self.batch_size < 1 or self.val_every < 2:
            raise ConfigError("minutes > 0, steps_per_round >= 1, batch_size >= 1 and val_every >= 2 are required")
        if self.window < 4 or self.pool < 1:
            raise ConfigError("window must be at least 4 frames and pool at least 1")


@dataclasses.dataclass(frozen=True)
class TrackedConfig:
    """How ``--method tracked`` hands PoseReg's estimate to the universal tracker (:mod:`anima.ego.tracked`)."""

    tracker: str = option("tracker", "universal tracker: shipped name, run directory or checkpoint")
    smooth: float = option(2.0, "Gaussian filter (std, frames) over PoseReg's states before the tracker follows "
                                "them (0: none; --method posereg: 0 unless given); validation-picked")
    max_joint_error: float = option(1.0, "the tracker env ends an episode as a fall when the mean joint error to "
                                         "the reference exceeds this (m; 0.5 in tracker training); validation-picked")
    kappa: float = option(KAPPA, "fail-safe: reset when V(s) < kappa x the typical value (set at calibration)")

    def __post_init__(self) -> None:
        if self.smooth < 0 or self.max_joint_error <= 0 or not 0 < self.kappa < 1:
            raise ConfigError("smooth >= 0, max_joint_error > 0 and 0 < kappa < 1 are required")


FORECAST_MODELS = ("erd", "aclstm")
"""``train --task forecast --method`` values: the baselines of :mod:`anima.synthesize.models`."""
TASK_METHODS = {"estimate": ("posereg", "mean-pose", "tracked"), "forecast": ("hold", *FORECAST_MODELS)}
"""The methods each ``--task`` takes."""


@dataclasses.dataclass(frozen=True)
class ForecastConfig:
    """Everything ``anima ego train --task forecast`` needs (:mod:`anima.ego.forecast`)."""

    model: str = option("erd", "erd or aclstm (set by --method)")
    seed: int = option(0, "random seed (initialization, window sampling)")
    minutes: float = option(5.0, "training CPU minutes (process time)")
    max_steps: int | None = option(None, "also stop after this many optimizer steps")
    steps_per_round: int = option(50, "optimizer steps between a validation check and a checkpoint")
    val_every: int = option(5, "every n-th training take (sorted by name) is held out for validation")
    past: int = option(30, "observed frames (1 s)")
    future: int = option(90, "forecast frames (3 s)")
    stride: int = option(30, "frames between forecast starts in validation and test (1 s)")
    batch_size: int = option(16, "windows per step")
    lr: float = option(1e-3, "Adam learning rate")
    grad_clip: float = option(5.0, "gradient-norm clip")
    hidden: int = option(128, "erd LSTM and MLP width")
    erd_layers: int = option(1, "erd LSTM layers")
    erd_noise: float = option(0.05, "erd: std of the Gaussian noise on its teacher-forced inputs (standardized)")
    aclstm_layers: int = option(2, "aclstm stacked LSTM layers")
    aclstm_hidden: int = option(128, "aclstm LSTM hidden size")
    ac_truth: int = option(5, "aclstm schedule: ground-truth input frames per period")
    ac_self: int = option(5, "aclstm schedule: self-fed input frames per period")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if self.model not in FORECAST_MODELS:
            raise ConfigError(f"model must be one of {FORECAST_MODELS}, not {self.model!r}")
        if min(self.past, self.future, self.stride, self.batch_size, self.steps_per_round, self.ac_truth) < 1:
            raise ConfigError("past, future, stride, batch_size, steps_per_round and ac_truth must be >= 1")
        if self.minutes <= 0 or self.val_every < 2 or self.ac_self < 0 or self.erd_noise < 0:
            raise ConfigError("minutes > 0, val_every >= 2, ac_self >= 0 and erd_noise >= 0 are required")
