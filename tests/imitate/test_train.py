"""Imitation training end to end on tiny budgets: smoke run, resume after kill -9, bad checkpoints and
configs, evaluation output."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from anima.checkpoint import load_checkpoint
from anima.errors import CheckpointError, ConfigError
from anima.imitate.config import ImitateConfig
from anima.imitate.evaluate import evaluate
from anima.imitate.runs import export_policy, load_run
from anima.imitate.train import time_to_success, train_imitation

TINY = {"steps_per_iteration": 256, "num_workers": 1, "envs_per_worker": 4, "epochs": 1, "minibatch_size": 128,
        "checkpoint_every": 1, "torch_threads": 1}


def _cli(*args):
    return [sys.executable, "-m", "anima.cli", *args]


def test_smoke_train_checkpoint_resume_evaluate(tmp_path):
    run = tmp_path / "run"
    cfg = ImitateConfig(iterations=2, **TINY)
    result = train_imitation(cfg, run, eval_every=1)
    assert result.state.iteration == 2 and (run / "checkpoint.pt").is_file()
    rows = (run / "eval.csv").read_text().splitlines()
    assert rows[0].startswith("iteration,env_steps,time_s,success,mpjpe_mm") and len(rows) == 3
    assert time_to_success(run) is None  # two tiny iterations do not track a walk
    more = train_imitation(ImitateConfig(iterations=3, **TINY), run, resume=True)
    assert more.state.iteration == 3 and more.state.env_steps == 3 * 256
    cfg2, policy, state = load_run(run)
    assert cfg2.rfc == "implicit" and state["iteration"] == 3
    metrics = evaluate(cfg2, policy, episodes=2)
    assert set(metrics) >= {"mpjpe_mm", "mpjpe_global_mm", "accel_err", "success_rate", "return",
                            "residual_torque_nm", "residual_force_pct_weight", "success_rate_no_residual"}
    # three tiny iterations cannot track a walk: the humanoid falls before the clip ends
    assert metrics["success_rate"] == 0.0 and metrics["frames"] < metrics["clip_frames"]
    shipped = export_policy(run, tmp_path / "slim.pt")
    assert load_run(shipped)[2]["iteration"] == 3


def test_resume_after_kill_minus_nine(tmp_path):
    run = tmp_path / "run"
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()]
    proc = subprocess.Popen(_cli("imitate", "--out", str(run), "--iterations", "200", "--no-progress", *flags),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not (run / "checkpoint.pt").is_file():
        time.sleep(0.2)
    time.sleep(1.0)  # let it write a few more
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = load_checkpoint(run / "checkpoint.pt")["state"]["iteration"]  # intact after the kill
    assert 1 <= saved < 200
    out = subprocess.run(_cli("imitate", "--out", str(run), "--resume", "--iterations", str(saved + 1),
                              "--no-progress"), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert load_checkpoint(run / "checkpoint.pt")["state"]["iteration"] == saved + 1


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    run = tmp_path / "run"
    train_imitation(ImitateConfig(iterations=1, **TINY), run)
    blob = (run / "checkpoint.pt").read_bytes()
    (run / "checkpoint.pt").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(CheckpointError):
        load_run(run)
    out = subprocess.run(_cli("evaluate", str(run)), capture_output=True, text=True, timeout=120)
    assert out.returncode == 1 and "checkpoint" in out.stderr and out.stderr.count("\n") == 1


def test_invalid_config_fails_before_any_work(tmp_path):
    run = tmp_path / "never"
    out = subprocess.run(_cli("imitate", "--out", str(run), "--rfc", "sometimes"), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1 and "rfc" in out.stderr
    assert not run.exists()
    with pytest.raises(ConfigError):
        ImitateConfig(clip="/no/such/clip.amc")


def test_evaluate_json_keys_on_a_run(tmp_path):
    run = tmp_path / "run"
    train_imitation(ImitateConfig(iterations=1, **TINY), run)
    out = subprocess.run(_cli("evaluate", str(run), "--json", "--episodes", "1"), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    assert {"mpjpe_mm", "mpjpe_global_mm", "accel_err", "success_rate", "return"} <= set(metrics)
