"""``anima ego run``: clear errors for the wrong video, and a tiny end-to-end run."""

from pathlib import Path

import numpy as np
import pytest
import torch

from anima.ego.posereg import Arch, Estimator, PoseReg, Stats
from anima.ego.state import STATE_DIM
from anima.ego.viz import read_headcam, run_video
from anima.errors import MalformedFileError
from anima.render import write_video


def _video(path: Path, size: int, fps: float, frames: int = 4) -> Path:
    rng = np.random.default_rng(0)
    write_video(path, (rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for _ in range(frames)), fps)
    return path


def _estimator() -> Estimator:
    torch.manual_seed(0)
    stats = Stats(np.zeros(STATE_DIM, np.float32), np.full(STATE_DIM, 0.1, np.float32), 1.0)
    stats.state_mean[1], stats.state_mean[0] = 1.0, 0.9  # upright tilt quaternion, standing height
    return Estimator(PoseReg(Arch(64, 16, 8)), stats)


def test_wrong_frame_rate_size_or_file_is_refused_by_name(tmp_path: Path):
    with pytest.raises(MalformedFileError, match=r"slow\.mp4: 25 frames/s; the head camera runs at 30"):
        read_headcam(_video(tmp_path / "slow.mp4", 64, 25.0), 64)
    with pytest.raises(MalformedFileError, match=r"big\.mp4: frames are 128x128 px; this model takes 64x64"):
        read_headcam(_video(tmp_path / "big.mp4", 128, 30.0), 64)
    with pytest.raises(FileNotFoundError, match="no such video"):
        read_headcam(tmp_path / "missing.mp4", 64)


def test_run_writes_the_estimate_beside_the_input(tmp_path: Path):
    info = run_video(_estimator(), _video(tmp_path / "cam.mp4", 64, 30.0), tmp_path / "out.mp4")
    assert info["frames"] == 4 and info["loop_fps"] > 0
    import imageio.v2 as imageio

    frames = imageio.mimread(tmp_path / "out.mp4")
    assert len(frames) == 4 and frames[0].shape == (192, 384, 3)


def test_run_with_the_tracker_shows_the_simulated_humanoid(tmp_path: Path):
    from anima.ego.tracked import Tracker

    info = run_video(_estimator(), _video(tmp_path / "cam.mp4", 64, 30.0, frames=6), tmp_path / "sim.mp4",
                     tracker=Tracker.load())
    assert info["frames"] == 6 and info["track_ms"] > 0 and 0 < info["full_loop_fps"] < info["loop_fps"]
    assert info["n_failsafe"] == 0  # no threshold, no fail-safe resets
