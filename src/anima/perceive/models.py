"""Where the perception commands get their inputs: the HumanEva cameras, CMU clips and the trained KinPose.

The shipped KinPose (``src/anima/assets/pretrained/perceive/kinpose.pt``) is the model of ``--run``-less
commands; a run directory's ``checkpoint.pt`` replaces it. The same for the refinement unit (``refine.pt``,
``--refiner``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from anima.paths import PRETRAINED
from anima.perceive.cameras import Camera, default_cache_path
from anima.perceive.lifter import CausalLifter

SHIPPED_KINPOSE = PRETRAINED / "perceive" / "kinpose.pt"
SHIPPED_REFINER = PRETRAINED / "perceive" / "refine.pt"


def cameras(refit: bool = False) -> dict[str, Camera]:
    """The recovered HumanEva cameras ``"S1/C1" -> Camera`` (cached: :func:`cameras.humaneva_cameras`)."""
    from anima.perceive.cameras import humaneva_cameras

    return humaneva_cameras(refit=refit)["cameras"]


def cmu_train_clips() -> dict[str, np.ndarray]:
    """The CMU training clips (``cmu_amc_large/splits/train.txt``) as HumanEva-15 joints at 60 Hz (cached)."""
    from anima.glamr.benchmark import clip_paths
    from anima.paths import require_data
    from anima.perceive.train import CMU_CLIPS
    from anima.perceive.virtual import load_cmu15

    clips = clip_paths([require_data(*CMU_CLIPS)])
    return load_cmu15(clips, cache=default_cache_path().with_name("cmu15_train.npz"))


@dataclasses.dataclass(frozen=True)
class KinPose:
    """A trained lifter and the sole offset (m) its foot metrics use."""

    model: CausalLifter
    sole_offset_m: float


def kinpose(run: str | Path | None = None) -> KinPose:
    """The KinPose of ``run`` (a run directory or checkpoint file), else the shipped one."""
    from anima.checkpoint import load_checkpoint
    from anima.errors import CheckpointError
    from anima.perceive.lifter import load_lifter
    from anima.perceive.train import FORMAT

    path = SHIPPED_KINPOSE if run is None else Path(run)
    if path.is_dir():
        path = path / "checkpoint.pt"
    payload = load_checkpoint(path)
    if payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a KinPose checkpoint (format {payload.get('format')!r}, want {FORMAT!r})")
    return KinPose(load_lifter(payload), float(payload["sole_offset_m"]))


def refiner(run: str | Path | None = None, iterations: int | None = None):
    """The refinement unit (:func:`anima.perceive.refine.load_refiner`) of ``run`` (a run directory or
    checkpoint file), else the shipped one."""
    from anima.perceive.refine import load_refiner

    path = SHIPPED_REFINER if run is None else Path(run)
    return load_refiner(path / "checkpoint.pt" if path.is_dir() else path, iterations)


def refine_cache_path() -> Path:
    """Where ``perceive train-refine`` caches its samples (:func:`anima.perceive.refine_train.load_data`)."""
    return default_cache_path().with_name("refine_frames.npz")
