"""Small benchmark sequences from the shipped CMU walk (no shared data needed)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from anima.glamr.benchmark import make_sequence
from anima.glamr.config import BenchmarkConfig

torch.set_num_threads(1)  # tiny networks: threads only add contention on a shared CPU

NOISE_FREE = {"rot_noise_deg": 0.0, "trans_noise_m": 0.0, "depth_scale_sigma": 0.0, "depth_jitter": 0.0,
              "pose_noise_deg": 0.0, "kp_noise_px": 0.0, "kp_outlier_rate": 0.0}


@pytest.fixture(scope="session")
def walk30(walk):
    """The shipped walk at 30 fps (86 frames)."""
    return dataclasses.replace(walk.resample(30.0).slice(0, 120), name="02_01")


@pytest.fixture(scope="session")
def sequence(walk30):
    return make_sequence(walk30, 0, BenchmarkConfig())


@pytest.fixture(scope="session")
def clean_sequence(walk30):
    """A noise-free sequence (estimates = ground truth in the camera frame, exact keypoints)."""
    return make_sequence(walk30, 0, BenchmarkConfig(**NOISE_FREE))
