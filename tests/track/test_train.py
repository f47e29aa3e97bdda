"""Tracker training end to end on tiny budgets: smoke train + eval JSON, exact resume (policy and
hard-negative weights), kill -9 then --resume, a library with a broken clip trains on the rest."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.cli import main
from anima.errors import CheckpointError, ConfigError
from anima.track.config import TrackConfig
from anima.track.runs import load_tracker, ship_tracker
from anima.track.train import train_tracker

TINY = {"steps_per_iteration": 128, "num_workers": 1, "envs_per_worker": 4, "epochs": 1, "minibatch_size": 64,
        "checkpoint_every": 1, "torch_threads": 1, "hidden": (32,), "value_hidden": (32,), "segment_seconds": 0.3}
EVAL_KEYS = {"clips", "frames", "success_rate", "mpjpe_mm", "mpjpe_global_mm", "accel_err", "residual_force_n",
             "success_rate_no_residual", "per_clip"}


def _config(clip_dir, tmp_path, iterations: int) -> TrackConfig:
    return TrackConfig(clips=(str(clip_dir),), cache_dir=str(tmp_path / "cache"), iterations=iterations, **TINY)


def test_smoke_train_then_eval_prints_one_json_object(clip_dir, tmp_path, capsys):
    (clip_dir / "broken.bvh").write_text("HIERARCHY\nnot a skeleton\n")  # the library trains on the rest
    run = tmp_path / "run"
    result = train_tracker(_config(clip_dir, tmp_path, 2), run)
    assert result.state.iteration == 2 and (run / "checkpoint.pt").is_file()
    assert len(load_checkpoint(run / "checkpoint.pt")["extra"]["library"]) == 2
    capsys.readouterr()
    assert main(["track", "eval", str(run), "--clips", str(clip_dir / "walk_a.amc"), "--cache-dir",
                 str(tmp_path / "cache"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert set(metrics) >= EVAL_KEYS and metrics["clips"] == 1
    assert set(metrics["per_clip"][0]) >= {"name", "frames", "success", "mpjpe_mm"}
    assert metrics["per_clip"][0]["name"] == "walk_a" and metrics["frames"] == metrics["per_clip"][0]["frames"]
    _check_shipped_copy(run, tmp_path)


def _check_shipped_copy(run, tmp_path) -> None:
    """The shipped file acts like its run (float16 weights: tiny differences, not a different policy), is
    much smaller, and keeps the normalizer in float32."""
    shipped = ship_tracker(run, tmp_path / "tracker.pt", info={"picked_on": "val"})
    cfg_run, policy_run, _ = load_tracker(run)
    cfg_ship, policy_ship, state = load_tracker(shipped)
    assert cfg_ship == cfg_run and state["iteration"] == 2
    assert shipped.stat().st_size < 0.7 * (run / "checkpoint.pt").stat().st_size
    obs = torch.randn(16, policy_run.obs_dim)
    with torch.no_grad():
        a_run, a_ship = policy_run.mean_action(obs), policy_ship.mean_action(obs)
        other = policy_run.mean_action(obs.flip(0))
    assert torch.allclose(a_run, a_ship, atol=2e-3 * float(a_run.abs().max()) + 1e-6)
    assert not torch.allclose(a_run, other)  # the comparison can fail: actions depend on the input
    payload = load_checkpoint(shipped)
    assert "optimizer" not in payload
    assert payload["policy"]["normalizer.mean"].dtype == payload["policy"]["normalizer.inv_std"].dtype == torch.float32
    assert payload["policy"]["actor.0.weight"].dtype == torch.float16
    with pytest.raises(CheckpointError, match="not a tracker checkpoint"):
        ship_tracker(_foreign_checkpoint(tmp_path), tmp_path / "bad.pt")


def _foreign_checkpoint(tmp_path):
    path = tmp_path / "foreign.pt"
    save_checkpoint(path, {"policy": {}, "extra": {}})
    return path


@pytest.mark.slow
def test_resume_continues_exactly_with_the_sampling_weights(clip_dir, tmp_path):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train_tracker(_config(clip_dir, tmp_path, 3), straight)
    train_tracker(_config(clip_dir, tmp_path, 1), split)
    train_tracker(_config(clip_dir, tmp_path, 3), split, resume=True)
    a, b = load_checkpoint(straight / "checkpoint.pt"), load_checkpoint(split / "checkpoint.pt")
    assert a["state"]["env_steps"] == b["state"]["env_steps"] == 3 * 128
    fa, fb = a["extra"]["hard_negative"]["failure"], b["extra"]["hard_negative"]["failure"]
    assert np.array_equal(fa, fb) and not np.all(fa == 1.0)  # the weights moved, identically
    _assert_same(a["policy"], b["policy"])
    _assert_same(a["optimizer"]["state"], b["optimizer"]["state"])


def _assert_same(a, b, where="") -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    else:
        assert np.array_equal(a, b), where


@pytest.mark.slow
def test_kill_minus_nine_then_resume(clip_dir, tmp_path):
    run = tmp_path / "run"
    flags = [f"--{k.replace('_', '-')}={','.join(map(str, v)) if isinstance(v, tuple) else v}"
             for k, v in TINY.items()]
    cli = [sys.executable, "-m", "anima.cli", "track", "train", "--out", str(run), "--cache-dir",
           str(tmp_path / "cache")]
    proc = subprocess.Popen([*cli, "--clips", str(clip_dir), "--iterations", "500", *flags],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and not (run / "checkpoint.pt").is_file():
        time.sleep(0.2)
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = load_checkpoint(run / "checkpoint.pt")["state"]["iteration"]  # intact after the kill
    assert 1 <= saved < 500
    out = subprocess.run([*cli, "--resume", "--iterations", str(saved + 1)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    resumed = load_checkpoint(run / "checkpoint.pt")
    assert resumed["state"]["iteration"] == saved + 1 and "hard_negative" in resumed["extra"]


def test_per_category_summary_on_a_hand_example(tmp_path):
    from anima.track.evaluate import by_category, read_categories

    manifest = tmp_path / "manifest.csv"
    manifest.write_text("file,clip,category\na.amc,a,walk\nb.amc,b,walk\nc.amc,c,jump\n")
    per_clip = [{"name": "a", "success": True, "mpjpe_mm": 20.0, "tracked_frames": 30},
                {"name": "b", "success": False, "mpjpe_mm": 50.0, "tracked_frames": 10},
                {"name": "c", "success": True, "mpjpe_mm": 40.0, "tracked_frames": 5},
                {"name": "d", "success": False, "mpjpe_mm": 90.0, "tracked_frames": 5}]
    out = by_category(per_clip, read_categories(manifest))
    assert out["walk"] == {"clips": 2, "success_rate": 0.5, "mpjpe_mm": 27.5}  # (20*30 + 50*10) / 40
    assert out["jump"]["success_rate"] == 1.0 and out["other"]["clips"] == 1
    (tmp_path / "bad.csv").write_text("name,kind\na,walk\n")
    with pytest.raises(ValueError, match=r"bad\.csv:1: needs the columns"):
        read_categories(tmp_path / "bad.csv")


def test_backend_and_address_reach_the_ppo_trainer():
    # `anima track train --backend ray --address ADDR` must build Ray rollout workers, not silently the process ones
    ppo = TrackConfig(clips=("x.amc",), backend="ray", address="10.0.0.1:6379").ppo_config()
    assert (ppo.backend, ppo.address) == ("ray", "10.0.0.1:6379")
    assert TrackConfig(clips=("x.amc",)).ppo_config().backend == "process"


def test_physics_reaches_the_tracking_env():
    # `anima track train --physics warp` must build MuJoCo Warp worlds, not silently MuJoCo C ones
    assert TrackConfig(clips=("x.amc",), physics="warp").env_config().physics == "warp"
    assert TrackConfig(clips=("x.amc",)).env_config().physics == "c"
    with pytest.raises(ConfigError, match="physics must be one of"):
        TrackConfig(clips=("x.amc",), physics="bullet")
