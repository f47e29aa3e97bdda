"""The configs of ``anima glamr``: the benchmark generator, training (infiller, ConvAE baseline, both trajectory
predictors) and the global optimization; and the method names. No heavy imports (``anima --help`` stays fast)."""

from __future__ import annotations

import dataclasses

import numpy as np

from anima.config import option
from anima.errors import ConfigError

METHODS = ("glamr", "glamr-noopt", "glamr-direct", "linear", "last-pose", "convae", "static")
"""The methods of ``anima glamr eval`` (:mod:`anima.glamr.pipeline` says what each does)."""

MODEL_SHARES = {"infiller": 0.4, "traj_ego": 0.25, "traj_global": 0.2, "convae": 0.15}
"""Fraction of ``minutes`` each network trains for, in this order."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything ``anima glamr train`` needs (one run trains the four networks one after the other)."""

    seed: int = option(0, "random seed (window sampling, masks, init, latents)")
    minutes: float = option(30.0, "total training CPU minutes (process time), split by MODEL_SHARES")
    max_steps: int | None = option(None, "also stop each network after this many steps (tests, fixed budgets)")
    steps_per_round: int = option(100, "optimizer steps between a validation check and a checkpoint")
    val_every: int = option(10, "every n-th training clip (sorted by name) is held out for validation")
    batch_size: int = option(64, "windows per step")
    lr_infiller: float = option(1e-3, "Adam learning rate of the infiller and the ConvAE")
    lr_traj: float = option(1e-3, "Adam learning rate of the trajectory predictors")
    grad_clip: float = option(5.0, "gradient-norm clip")
    w_kl: float = option(1e-3, "KL weight of both CVAEs")
    w_dphi: float = option(0.1, "extra heading-change loss weight of the ego trajectory predictor")
    hidden_frames: tuple[int, ...] = option((10, 40), "infiller training: hidden span length range, frames")
    traj_frames: tuple[int, ...] = option((30, 90), "trajectory predictor training window length range, frames "
                                          "(one length per batch; 30 keeps the short running clips)")
    pose_noise_deg: float = option(3.0, "trajectory predictor training: hinge-angle noise on its input, degrees")
    d_model: int = option(128, "infiller Transformer width")
    infill_residual: bool = option(True, "the infiller decodes a correction of linear interpolation")
    nz: int = option(32, "latent size of both CVAEs")
    hidden: int = option(128, "trajectory LSTM hidden size")
    threads: int = option(1, "torch CPU threads")

    def __post_init__(self) -> None:
        if self.minutes <= 0 or self.steps_per_round < 1 or self.batch_size < 1 or self.val_every < 2:
            raise ConfigError("minutes > 0, steps_per_round >= 1, batch_size >= 1 and val_every >= 2 are required")
        lo, hi = self.hidden_frames
        if not 1 <= lo <= hi <= 40:
            raise ConfigError("hidden_frames must be 1 <= lo <= hi <= 40 (the 30 infilled + 10 look-ahead frames)")
        if len(self.traj_frames) != 2 or not 2 <= self.traj_frames[0] <= self.traj_frames[1]:
            raise ConfigError("traj_frames must be a range (lo, hi) with 2 <= lo <= hi")


@dataclasses.dataclass(frozen=True)
class OptimConfig:
    """Weights, scales and schedule of the global optimization (scales in the units of each residual)."""

    iters_cam: int = option(150, "stage 1 iterations (cameras only)")
    iters_all: int = option(300, "stage 2 iterations (cameras and trajectories)")
    lr_cam: float = option(1e-2, "stage 1 Adam learning rate")
    lr_all: float = option(3e-3, "stage 2 Adam learning rate")
    w_2d: float = option(1.0, "2D keypoint term weight")
    w_rot: float = option(0.1, "camera-frame root rotation term weight (validation pick, docs/results/glamr.md)")
    w_trans: float = option(0.1, "camera-frame root translation term weight (depth is ambiguous)")
    w_reg: float = option(100.0, "egocentric trajectory regularizer weight (validation pick)")
    w_smooth: float = option(1.0, "camera smoothness weight")
    cam_smooth_order: int = option(2, "camera smoothness on first (1, thesis: still cameras) or second (2: steady "
                                      "motion) differences of the camera rotation and centre")
    w_roll: float = option(1.0, "camera roll weight")
    s_px: float = option(10.0, "2D residual scale, px")
    s_rot: float = option(0.1, "rotation residual scale (Frobenius)")
    s_trans: float = option(0.3, "camera-frame translation residual scale, m")
    s_dxy: float = option(0.02, "per-frame xy step residual scale, m")
    s_z: float = option(0.05, "root height residual scale, m")
    s_tilt: float = option(0.1, "6D tilt residual scale")
    s_dphi: float = option(0.02, "per-frame heading change residual scale, rad")
    s_cam: float = option(0.02, "camera change scale per frame^order (m, Frobenius)")
    s_roll: float = option(0.05, "camera roll scale")

    def __post_init__(self) -> None:
        if self.cam_smooth_order not in (1, 2):
            raise ConfigError(f"cam_smooth_order must be 1 or 2, not {self.cam_smooth_order}")


@dataclasses.dataclass(frozen=True)
class BenchmarkConfig:
    """Every constant of the generator (module docstring for what each one does)."""

    fps: float = option(30.0, "frame rate of the sequences (clips are resampled), Hz")
    min_frames: int = option(30, "clips shorter than this after resampling are skipped")
    image_size: tuple[int, ...] = option((1000, 1000), "full image (w, h), px")
    focal: float = option(1000.0, "focal length, px")
    distance: tuple[float, ...] = option((3.5, 7.0), "camera distance range, m")
    height: tuple[float, ...] = option((0.8, 2.0), "camera height range, m")
    smooth_s: float = option(1.0, "Gaussian smoothing of the root path the camera follows, s")
    bearing_drift: float = option(0.3, "walk-along bearing drift, rad/s (smoothed random walk)")
    jitter_m: float = option(0.03, "hand-held jitter of camera position and aim, m")
    crop: tuple[int, ...] = option((300, 600), "crop window (w, h), px")
    crop_amplitude: float = option(120.0, "horizontal sinusoid amplitude of the crop centre, px (digest: 200)")
    crop_period: float = option(120.0, "period of the crop sinusoid, frames")
    box_margin: float = option(0.15, "the joints' 2D box grown by this fraction of its size")
    occlusion_every: float = option(300.0, "one extra long occlusion per this many frames (Poisson mean)")
    occlusion_frames: tuple[int, ...] = option((5, 200), "long-occlusion length range, frames")
    rot_noise_deg: float = option(4.0, "root rotation error per axis, degrees")
    trans_noise_m: float = option(0.03, "root translation error per axis, m")
    depth_scale_sigma: float = option(0.1, "log-std of the per-clip depth scale")
    depth_jitter: float = option(0.03, "per-frame relative depth jitter")
    pose_noise_deg: float = option(3.0, "hinge-angle error, degrees")
    kp_noise_px: float = option(3.0, "2D keypoint noise, px")
    kp_outlier_rate: float = option(0.03, "fraction of keypoints that are outliers")

    @property
    def intrinsics(self) -> np.ndarray:
        w, h = self.image_size
        return np.array([[self.focal, 0.0, w / 2], [0.0, self.focal, h / 2], [0.0, 0.0, 1.0]])
