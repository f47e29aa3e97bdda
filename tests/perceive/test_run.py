"""``anima perceive run``: the input format is validated with clear errors; video, poses and metrics come out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from anima.checkpoint import save_checkpoint
from anima.cli import main
from anima.errors import MalformedFileError
from anima.perceive.lifter import CausalLifter, LifterArch
from anima.perceive.models import SHIPPED_REFINER
from anima.perceive.run import read_keypoints, resample
from anima.perceive.train import FORMAT

from .conftest import synthetic_cameras, synthetic_motion


def _write_input(path: Path, frames: int = 12, **override) -> Path:
    cam = synthetic_cameras()[0]
    joints = synthetic_motion(frames)
    arrays = {"keypoints_2d": cam.project(joints), "confidence": np.ones((frames, 15)), "K": cam.K, "R": cam.R,
              "t": cam.t, "fps": np.float64(60.0), "gt_3d": joints}
    arrays.update(override)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


@pytest.fixture
def tiny_run(tmp_path) -> Path:
    torch.manual_seed(0)
    arch = LifterArch((3, 3), channels=8, dropout=0.0)
    model = CausalLifter(arch)
    path = tmp_path / "tiny.pt"
    save_checkpoint(path, {"format": FORMAT, "arch": {"widths": [3, 3], "channels": 8, "dropout": 0.0},
                           "best_state": model.state_dict(), "sole_offset_m": 0.08})
    return path


def test_run_writes_video_poses_and_the_metrics_of_eval(tmp_path, tiny_run, capsys):
    src = _write_input(tmp_path / "kp.npz")
    video, poses = tmp_path / "out.mp4", tmp_path / "poses.npz"
    assert main(["perceive", "run", str(src), "-o", str(video), "--out-npz", str(poses), "--run", str(tiny_run),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 12 and video.stat().st_size > 1000
    assert {"mpjpe", "pa_mpjpe", "accel", "fs", "gp"} <= set(out)
    with np.load(poses) as f:
        assert f["joints_3d"].shape == (12, 15, 3) and float(f["fps"]) == 60.0


def test_run_tracked_shows_the_humanoid_beside_the_estimate(tmp_path, tiny_run, capsys):
    import imageio.v2 as imageio

    src = _write_input(tmp_path / "kp.npz", frames=20)
    video, poses = tmp_path / "out.mp4", tmp_path / "poses.npz"
    assert main(["perceive", "run", str(src), "--model", "tracked", "-o", str(video), "--out-npz", str(poses),
                 "--run", str(tiny_run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 10 and out["rate_hz"] == 30.0 and out["resets"] >= 0  # 20 frames at 60 Hz
    assert set(out["rows"]) == {"tracked", "tracked_bones", "reference", "smoothed", "kinematic"}
    frame = imageio.get_reader(video).get_data(0)
    half = frame.shape[1] // 2
    assert frame.shape[1] == 2 * 600 and frame.shape[0] == 464  # two panels of the camera's 2 (cx, cy), in 8 px
    assert frame[:, :half].std() > frame[:, half:].std() / 4  # the rendered scene, not an empty panel
    with np.load(poses) as f:
        assert f["joints_3d"].shape == (10, 15, 3) and float(f["fps"]) == 30.0


@pytest.mark.skipif(not SHIPPED_REFINER.is_file(), reason="no shipped refinement unit")
def test_run_tracked_with_refine_adds_the_refined_rows(tmp_path, tiny_run, capsys):
    src = _write_input(tmp_path / "kp.npz", frames=20)
    assert main(["perceive", "run", str(src), "--model", "tracked", "--refine", "-o", str(tmp_path / "out.mp4"),
                 "--run", str(tiny_run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["rows"]) == {"tracked", "tracked_bones", "refined", "refined_bones", "reference", "smoothed",
                                "kinematic"}
    assert out["rows"]["refined"]["mpjpe"] != pytest.approx(out["rows"]["reference"]["mpjpe"], rel=1e-3)


def test_run_tracked_on_a_fitted_body_simulates_that_body(tmp_path, tiny_run, capsys):
    src = _write_input(tmp_path / "kp.npz", frames=20)
    poses = tmp_path / "poses.npz"
    assert main(["perceive", "run", str(src), "--model", "tracked", "--body", "segments", "-o",
                 str(tmp_path / "out.mp4"), "--out-npz", str(poses), "--run", str(tiny_run), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 10 and set(out["rows"]) == {"tracked", "tracked_bones", "reference", "smoothed",
                                                        "kinematic"}
    with np.load(poses) as f:
        joints = f["joints_3d"]
    thigh = np.linalg.norm(joints[:, 9] - joints[:, 8], axis=-1)  # lhip -> lknee: rigid, the fitted body's
    np.testing.assert_allclose(thigh, thigh[0], atol=1e-6)
    assert abs(thigh[0] - 0.383) > 1e-3  # not cmu08's thigh


def test_body_needs_the_tracked_model(tmp_path, tiny_run, capsys):
    src = _write_input(tmp_path / "kp.npz")
    assert main(["perceive", "run", str(src), "--body", "segments", "-o", str(tmp_path / "o.mp4"), "--run",
                 str(tiny_run)]) != 0
    assert "--body needs --model tracked" in capsys.readouterr().err


@pytest.mark.parametrize(("override", "message"), [
    ({"keypoints_2d": np.zeros((12, 17, 2))}, r"keypoints_2d: expected shape \[T, 15, 2\], got \[12, 17, 2\]"),
    ({"K": None}, r"missing key 'K'"),
    ({"R": 2.0 * np.eye(3)}, r"R: not a rotation"),
    ({"confidence": np.full((12, 15), 1.5)}, r"confidence: values must lie in \[0, 1\]"),
    ({"fps": np.float64(0.0)}, r"fps: must be > 0"),
    ({"gt_3d": np.zeros((11, 15, 3))}, r"gt_3d: expected shape \[12, 15, 3\]"),
    ({"keypoints_2d": np.full((12, 15, 2), np.nan)}, r"keypoints_2d: non-finite"),
])
def test_bad_inputs_name_the_file_and_the_key(tmp_path, override, message):
    src = _write_input(tmp_path / "bad.npz", **override)
    with pytest.raises(MalformedFileError, match=message) as err:
        read_keypoints(src)
    assert str(err.value).startswith(str(src))


def test_not_an_npz_is_a_clear_error(tmp_path, tiny_run, capsys):
    bad = tmp_path / "kp.npz"
    bad.write_text("hello")
    assert main(["perceive", "run", str(bad), "-o", str(tmp_path / "x.mp4"), "--run", str(tiny_run)]) == 1
    assert "kp.npz: not a readable npz" in capsys.readouterr().err


def test_resampling_keeps_linear_motion_and_drops():
    t = np.arange(10, dtype=float)
    values = np.stack([t, 2 * t], axis=-1)[:, None, :]  # [10, 1, 2], linear in time
    conf = np.ones((10, 1))
    conf[4] = 0.0
    up, up_conf = resample(values, 30.0, 60.0, conf)
    assert len(up) == 19
    np.testing.assert_allclose(up[:, 0, 0], np.arange(19) / 2.0)
    assert up_conf[7, 0] == 0 and up_conf[8, 0] == 0 and up_conf[9, 0] == 0 and up_conf[10, 0] == 1
    down, _ = resample(up, 60.0, 30.0)
    np.testing.assert_allclose(down, values)
