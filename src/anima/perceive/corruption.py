"""Detector-like corruption of ground-truth 2D keypoints: what a 2D detector (OpenPose-style) would output.

``corrupt(keypoints, rng, cfg)`` returns ``(keypoints, confidence)`` for ``[T, J, 2]`` pixel keypoints:

1. **Pixel noise**: every coordinate gets ``N(0, cfg.noise_px)``.
2. **Jitter bursts**: bursts start at each frame with probability ``cfg.burst_rate_hz / fps`` and last
   ``U{cfg.burst_frames}`` frames; each burst picks ``1..cfg.burst_joints`` joints which get an extra
   ``N(0, cfg.burst_px)`` per coordinate and per frame (the flicker of a detector that hesitates between
   two limbs) and a confidence ``U(cfg.burst_confidence)``.
3. **Dropped joints**: each (frame, joint) is dropped with probability ``cfg.drop_rate``; a dropped joint
   has confidence 0 and coordinates (0, 0), as OpenPose writes a joint it did not find.

Kept joints have confidence ``U(cfg.confidence)``. The clean variant is the ground truth with confidence 1.
Each (take, camera) draws from ``numpy.random.default_rng([cfg.seed, crc32(key)])`` (:func:`keyed_rng`), so
the corrupted test input is the same on every machine and in every run.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from anima.config import option
from anima.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class CorruptionConfig:
    """The detector model of the ``noisy`` input (module docstring)."""

    seed: int = option(0, "seed of the corruption (combined with each take's name)")
    noise_px: float = option(3.0, "per-coordinate Gaussian pixel noise, px")
    drop_rate: float = option(0.05, "probability that a (frame, joint) is dropped (confidence 0)")
    burst_rate_hz: float = option(0.5, "jitter bursts per second")
    burst_frames: tuple[int, ...] = option((3, 10), "burst length range, frames (inclusive)")
    burst_joints: int = option(3, "a burst hits 1..this many joints")
    burst_px: float = option(15.0, "extra per-coordinate Gaussian jitter within a burst, px")
    confidence: tuple[float, ...] = option((0.7, 1.0), "confidence range of a kept joint")
    burst_confidence: tuple[float, ...] = option((0.2, 0.6), "confidence range of a jittered joint")

    def __post_init__(self) -> None:
        lo, hi = self.burst_frames
        if not (self.noise_px >= 0 and 0 <= self.drop_rate < 1 and self.burst_rate_hz >= 0 and 1 <= lo <= hi
                and self.burst_joints >= 1 and self.burst_px >= 0):
            raise ConfigError("corruption: need noise_px >= 0, 0 <= drop_rate < 1, burst_rate_hz >= 0, "
                              "1 <= burst_frames lo <= hi, burst_joints >= 1, burst_px >= 0")


def keyed_rng(seed: int, key: str) -> np.random.Generator:
    """The generator of one (take, camera): independent of the order takes are processed in."""
    return np.random.default_rng([seed, zlib.crc32(key.encode())])


def burst_mask(num_frames: int, num_joints: int, fps: float, rng: np.random.Generator,
               cfg: CorruptionConfig) -> np.ndarray:
    """``[T, J]`` bool: the (frame, joint) pairs inside a jitter burst."""
    mask = np.zeros((num_frames, num_joints), dtype=bool)
    starts = np.flatnonzero(rng.random(num_frames) < cfg.burst_rate_hz / fps)
    lo, hi = cfg.burst_frames
    for start in starts:
        length = int(rng.integers(lo, hi + 1))
        joints = rng.choice(num_joints, size=int(rng.integers(1, min(cfg.burst_joints, num_joints) + 1)),
                            replace=False)
        mask[start : start + length, joints] = True
    return mask


def corrupt(keypoints: np.ndarray, fps: float, rng: np.random.Generator, cfg: CorruptionConfig
            ) -> tuple[np.ndarray, np.ndarray]:
    """Detector-like ``(keypoints [T, J, 2], confidence [T, J])`` from clean ``keypoints [T, J, 2]`` (px)."""
    t, j, _ = keypoints.shape
    noisy = keypoints + rng.normal(0.0, cfg.noise_px, keypoints.shape)
    confidence = rng.uniform(*cfg.confidence, size=(t, j))
    burst = burst_mask(t, j, fps, rng, cfg)
    noisy[burst] += rng.normal(0.0, cfg.burst_px, (int(burst.sum()), 2))
    confidence[burst] = rng.uniform(*cfg.burst_confidence, size=int(burst.sum()))
    dropped = rng.random((t, j)) < cfg.drop_rate
    noisy[dropped] = 0.0
    confidence[dropped] = 0.0
    return noisy, confidence


def clean(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The clean variant: the keypoints as they are, confidence 1."""
    return keypoints.copy(), np.ones(keypoints.shape[:2])
