"""Tiny end-to-end runs: make-data, train (exact resume), every eval method, the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.cli import main
from anima.glamr.benchmark import load_split, make_sequence, save_sequence
from anima.glamr.config import METHODS, BenchmarkConfig, OptimConfig, TrainConfig
from anima.glamr.evaluate import evaluate
from anima.glamr.pipeline import Models
from anima.glamr.train import train

TINY = {"max_steps": 2, "steps_per_round": 1, "batch_size": 4, "d_model": 16, "nz": 4, "hidden": 16,
        "val_every": 3, "minutes": 60.0}


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory, walk):
    out = tmp_path_factory.mktemp("glamr_data")
    clip = walk.resample(30.0)
    for i, start in enumerate((0, 8, 16)):  # three overlapping 70-frame clips (windows need 50 / 60 frames)
        seq = make_sequence(dataclasses.replace(clip.slice(start, start + 70), name=f"c{i}"), 0, BenchmarkConfig())
        save_sequence(out / f"c{i}.npz", seq)
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, data_dir):
    out = tmp_path_factory.mktemp("glamr_run")
    train(TrainConfig(**TINY), data_dir, out)
    return out


def test_training_writes_all_networks_and_resumes_exactly(tmp_path, data_dir, run_dir):
    log = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    assert {r["model"] for r in log} == {"infiller", "convae", "traj_ego", "traj_global"}
    assert all(np.isfinite(r["val"]) for r in log)
    half = TrainConfig(**{**TINY, "max_steps": 1})
    train(half, data_dir, tmp_path, only=("infiller",))
    train(TrainConfig(**TINY), data_dir, tmp_path, resume=True, only=("infiller",))
    full, resumed = load_checkpoint(run_dir / "infiller.pt"), load_checkpoint(tmp_path / "infiller.pt")
    assert resumed["step"] == full["step"] == 2
    for key, value in full["state"].items():
        torch.testing.assert_close(resumed["state"][key], value, msg=key)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_evaluates(data_dir, run_dir, method):
    seqs = load_split(data_dir)[:1]
    models = Models.load(run_dir)
    res = evaluate(seqs, method, models, samples=2, optim=OptimConfig(iters_cam=2, iters_all=2))
    assert set(res.metrics) == {"g_mpjpe", "pa_mpjpe_visible", "pa_mpjpe_occluded", "accel"}
    assert all(np.isfinite(v) for v in res.metrics.values()), res.metrics
    assert res.windows == 1


def test_static_is_worse_than_true_cameras_on_a_moving_camera(data_dir):
    seqs = load_split(data_dir)
    static = evaluate(seqs, "static", None).metrics["g_mpjpe"]
    oracle = evaluate(seqs, "linear", None).metrics["g_mpjpe"]
    assert oracle < static  # the camera moves: holding the first camera misplaces the person


def test_cli_make_data_eval_and_missing_run(tmp_path, capsys):
    from anima.paths import MOCAP_ASSETS

    assert main(["glamr", "make-data", "--clips", str(MOCAP_ASSETS / "02_01.amc"), "--out", str(tmp_path / "d"),
                 "--min-frames", "30"]) == 0
    index = json.loads((tmp_path / "d" / "index.json").read_text())
    assert [r["clip"] for r in index["sequences"]] == ["02_01"]
    capsys.readouterr()
    assert main(["glamr", "eval", "--data", str(tmp_path / "d"), "--model", "last-pose", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "last-pose" and out["windows"] >= 1 and out["g_mpjpe"] > 0
    assert main(["glamr", "eval", "--data", str(tmp_path / "d"), "--model", "glamr", "--run", str(tmp_path)]) == 1
    assert "no glamr checkpoints" in capsys.readouterr().err
