"""Training configuration of the forecasting models (one dataclass, model-specific defaults resolved once)."""

from __future__ import annotations

import dataclasses

from anima.config import option
from anima.errors import ConfigError

MODELS = ("cvae", "dsf", "dlow")
DATASETS = ("humaneva", "cmu")

# Per-model defaults for the fields left at None. Epoch counts are sized to ~20-30 min on one CPU thread
# (the authors' 500 epochs took ~1 h (CVAE) and ~5 h (DLow) in float64 here, ANCHORS.md). The samplers use
# the authors' lr 1e-4 doubled for the short budget: 5e-4 saturated their tanh layer (issue 11).
MODEL_DEFAULTS = {
    "cvae": {"epochs": 300, "batch_size": 64, "lr": 1e-3, "val_every": 10},
    "dlow": {"epochs": 40, "batch_size": 16, "lr": 2e-4, "val_every": 1},
    "dsf": {"epochs": 40, "batch_size": 16, "lr": 2e-4, "val_every": 1},
}


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything ``anima forecast train`` needs; fields left ``None`` take the model's default."""

    dataset: str = option("humaneva", "humaneva | cmu")
    model: str = option("cvae", "cvae | dsf | dlow")
    seed: int = option(0, "random seed (data sampling, init, latents)")
    epochs: int | None = option(None, "epochs (cvae 300, dsf/dlow 40)")
    windows_per_epoch: int = option(1000, "training windows (contexts) drawn per epoch")
    batch_size: int | None = option(None, "contexts per step (cvae 64, dsf/dlow 16)")
    lr: float | None = option(None, "Adam learning rate (cvae 1e-3, dsf/dlow 5e-4)")
    lr_const_frac: float = option(0.2, "fraction of epochs at constant lr before a linear decay to 0")
    nz: int = option(128, "CVAE latent size n_z")
    hidden: int = option(128, "GRU hidden size")
    dec_mlp: tuple[int, ...] = option((256,), "CVAE per-step decoder MLP widths (authors: 300,200)")
    residual: bool = option(True, "CVAE decoder predicts pose changes (--no-residual: poses, as the authors)")
    sampler_mlp: tuple[int, ...] = option((256,), "DSF/DLow MLP widths before the K*n_z heads (authors: 1024,512)")
    beta_vae: float = option(0.01, "CVAE KL weight (0.01 HumanEva-I)")
    lambda_v: float = option(1000.0, "CVAE continuity weight on the first predicted pose")
    num_samples: int = option(50, "K (DLow maps) or N (DSF budget)")
    beta: float = option(1.0, "DLow KL weight")
    lambda_d: float = option(50.0, "DLow diversity energy weight")
    lambda_r: float = option(2.0, "DLow reconstruction energy weight")
    sigma_d: float = option(20.0, "DLow RBF scale sigma_d, meters^2")
    dpp_scale: float = option(0.05, "DSF similarity scale k in exp(-k d^2), 1/meters^2")
    dpp_rho: float = option(0.9, "DSF quality radius: prior mass inside R")
    cvae: str | None = option(None, "frozen CVAE for dsf/dlow: a run dir or checkpoint (default: shipped)")
    threads: int = option(1, "torch CPU threads")
    max_minutes: float | None = option(None, "stop (after checkpointing) once this much training time is spent")
    val_every: int | None = option(None, "epochs between validation passes (cvae 10, dsf/dlow 1)")
    val_windows: int = option(64, "validation windows scored per pass (spread over the validation split)")

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ConfigError(f"unknown model {self.model!r}; valid: {', '.join(MODELS)}")
        if self.dataset not in DATASETS:
            raise ConfigError(f"unknown dataset {self.dataset!r}; valid: {', '.join(DATASETS)}")
        for name in ("windows_per_epoch", "nz", "hidden", "threads", "val_windows"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1")
        for name in ("dec_mlp", "sampler_mlp"):
            if not getattr(self, name) or min(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must list positive widths, got {getattr(self, name)!r}")
        if self.num_samples < 2:
            raise ConfigError("num_samples must be >= 2")

    def resolved(self) -> TrainConfig:
        """A copy with every ``None`` model default filled in."""
        fill = {k: v for k, v in MODEL_DEFAULTS[self.model].items() if getattr(self, k) is None}
        return dataclasses.replace(self, **fill)
