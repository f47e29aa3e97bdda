"""Smoke runs: checkpoint + exact resume with periodic evaluation, the baselines, the commands, bad configs."""

from __future__ import annotations

import json

import pytest

from anima.cli import main
from anima.design.config import DesignConfig
from anima.design.runs import load_run, ship
from anima.design.train import EVAL_FIELDS, member_designs, member_seed, read_eval, train_design
from anima.errors import CheckpointError, ConfigError

TINY = {"iterations": 2, "steps_per_iteration": 128, "num_workers": 1, "envs_per_worker": 4, "epochs": 1,
        "minibatch_size": 128, "max_exec_steps": 30, "gnn": (16, 16), "jsmlp": (16,), "value_hidden": (16,),
        "eval_every": 1, "eval_episodes": 1}


def test_smoke_train_checkpoints_resumes_and_evaluates(tmp_path):
    run = tmp_path / "run"
    cfg = DesignConfig(env="locomotion-2d", **TINY)
    summary = train_design(cfg, run)
    assert summary["iterations"] == 2 and summary["env_steps"] == 2 * 128
    for name in ("checkpoint.pt", "progress.csv", "design.yaml", "final_design.json", "final_design.xml",
                 "eval.csv"):
        assert (run / name).is_file(), name
    rows = read_eval(run)
    assert [r["iteration"] for r in rows] == [1, 2] and set(rows[0]) == set(EVAL_FIELDS)
    more = train_design(DesignConfig(env="locomotion-2d", **{**TINY, "iterations": 3}), run, resume=True)
    assert more["iterations"] == 3 and more["env_steps"] == 3 * 128
    assert len((run / "progress.csv").read_text().strip().splitlines()) == 1 + 3
    assert [r["iteration"] for r in read_eval(run)] == [1, 2, 3]
    with pytest.raises(ConfigError, match="different design config"):
        train_design(DesignConfig(env="swimmer", **TINY), run, resume=True)
    # commands: evaluate (mean and sampled) / export / ship
    assert main(["design", "evaluate", str(run), "--json", "--episodes", "1"]) == 0
    assert main(["design", "export", str(run), "-o", str(tmp_path / "body.xml"), "--json",
                 str(tmp_path / "body.json"), "--controller", str(tmp_path / "ctrl.pt")]) == 0
    import mujoco

    body = mujoco.MjModel.from_xml_path(str(tmp_path / "body.xml"))
    assert body.nu >= 1 and body.body(1).name == "design_n0" and body.ngeom == load_run(run).design.num_nodes
    shipped = ship(run, tmp_path / "ship.pt")
    assert shipped.stat().st_size < 2e6
    assert load_run(tmp_path / "ctrl.pt").design.num_joints == load_run(run).design.num_joints


def test_evaluate_json_keys_and_sampled_controls(tmp_path, capsys):
    run = tmp_path / "run"
    train_design(DesignConfig(env="swimmer", method="no-gnn", **{**TINY, "iterations": 1}), run)
    capsys.readouterr()
    outs = []
    for extra in ([], ["--sampled"]):
        assert main(["design", "evaluate", str(run), "--json", "--episodes", "2", *extra]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    for out in outs:
        assert {"env", "method", "reward", "distance_m", "num_joints", "episodes"} <= set(out)
        assert out["env"] == "swimmer" and out["method"] == "no-gnn" and out["episodes"] == 2
    assert outs[0]["control"] == "mean" and outs[1]["control"] == "sampled"
    assert outs[0]["reward"] != outs[1]["reward"]  # std ~1 controls are not the mean


def test_random_search_trains_each_member_on_its_own_seeds(tmp_path):
    run = tmp_path / "rgs"
    cfg = DesignConfig(env="gap-crosser", method="random-search", population=2, **{**TINY, "iterations": 2})
    summary = train_design(cfg, run)
    for k in (0, 1):
        assert (run / f"member{k}" / "checkpoint.pt").is_file() and read_eval(run / f"member{k}")
    assert summary["env_steps"] == 2 * 128 and summary["best_member"] in (0, 1)
    assert load_run(run).design.num_joints == summary["num_joints"]
    # the populations of two envs (same run seed) differ, as do the members
    flat = DesignConfig(env="locomotion-2d", method="random-search", population=2, **{**TINY, "iterations": 2})
    assert member_seed(cfg, 0) != member_seed(flat, 0) and member_seed(cfg, 0) != member_seed(cfg, 1)
    a, b = member_designs(cfg), member_designs(flat)
    assert any((x.parent != y.parent) or (x.attrs != y.attrs).any() for x, y in zip(a, b, strict=True))
    with pytest.raises(ConfigError, match="population"):
        train_design(DesignConfig(env="swimmer", method="random-search", population=4, **TINY), tmp_path / "x")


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
