"""A few-iteration smoke run that checkpoints and resumes, the baselines, the commands and bad configs."""

from __future__ import annotations

import json

import pytest

from anima.cli import main
from anima.design.config import DesignConfig
from anima.design.runs import load_run, ship
from anima.design.train import train_design
from anima.errors import CheckpointError, ConfigError

TINY = {"iterations": 2, "steps_per_iteration": 256, "num_workers": 1, "envs_per_worker": 4, "epochs": 1,
        "minibatch_size": 256, "max_exec_steps": 30, "gnn": (16, 16), "jsmlp": (16,), "value_hidden": (16,)}


def test_smoke_train_checkpoints_and_resumes(tmp_path):
    run = tmp_path / "run"
    cfg = DesignConfig(env="locomotion-2d", **TINY)
    summary = train_design(cfg, run)
    assert summary["iterations"] == 2 and summary["env_steps"] == 2 * 256
    for name in ("checkpoint.pt", "progress.csv", "design.yaml", "final_design.json", "final_design.xml"):
        assert (run / name).is_file(), name
    more = train_design(DesignConfig(env="locomotion-2d", **{**TINY, "iterations": 3}), run, resume=True)
    assert more["iterations"] == 3 and more["env_steps"] == 3 * 256
    rows = (run / "progress.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3
    with pytest.raises(ConfigError, match="different design config"):
        train_design(DesignConfig(env="swimmer", **TINY), run, resume=True)
    # commands: evaluate / export / ship and an env name
    assert main(["design", "evaluate", str(run), "--json", "--episodes", "1"]) == 0
    assert main(["design", "export", str(run), "-o", str(tmp_path / "body.xml"), "--json",
                 str(tmp_path / "body.json")]) == 0
    import mujoco

    assert mujoco.MjModel.from_xml_path(str(tmp_path / "body.xml")).nu >= 1
    shipped = ship(run, tmp_path / "ship.pt")
    assert shipped.stat().st_size < 2e6
    assert load_run(shipped).design.num_joints == load_run(run).design.num_joints


def test_evaluate_json_keys(tmp_path, capsys):
    run = tmp_path / "run"
    train_design(DesignConfig(env="swimmer", method="no-gnn", **{**TINY, "iterations": 1}), run)
    capsys.readouterr()
    assert main(["design", "evaluate", str(run), "--json", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"env", "reward", "num_joints"} <= set(out) and out["env"] == "swimmer"


def test_random_search_trains_each_member(tmp_path):
    run = tmp_path / "rgs"
    cfg = DesignConfig(env="gap-crosser", method="random-search", population=2, **{**TINY, "iterations": 2})
    summary = train_design(cfg, run)
    assert (run / "member0" / "checkpoint.pt").is_file() and (run / "member1" / "checkpoint.pt").is_file()
    assert summary["env_steps"] == 2 * 256 and summary["best_member"] in (0, 1)
    assert load_run(run).design.num_joints == summary["num_joints"]


def test_bad_configs_rejected(tmp_path):
    with pytest.raises(ConfigError, match="env must be one of"):
        DesignConfig(env="walker")
    with pytest.raises(ConfigError, match="method"):
        DesignConfig(method="evolution")
    with pytest.raises(ConfigError):
        DesignConfig(population=0)
    assert main(["design", "train", "--env", "nowhere", "--out", str(tmp_path / "x")]) == 1
    assert main(["design", "train", "--env", "swimmer", "--epochs", "two", "--out", str(tmp_path / "x")]) == 1
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError):
        load_run(tmp_path / "bad.pt")
    with pytest.raises(FileNotFoundError):
        load_run(tmp_path / "missing")
