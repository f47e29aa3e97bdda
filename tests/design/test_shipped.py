"""The shipped designs and controllers: one per method and env, small, loadable by env name, runnable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anima.cli import main
from anima.design.config import METHODS
from anima.design.envs import env_names
from anima.design.runs import load_run, shipped_path
from anima.design.train import evaluate_design


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("env", env_names())
def test_shipped_design_loads_by_env_name(env, method):
    path = shipped_path(env, method)
    if not path.is_file():
        pytest.skip(f"no shipped {method} design for {env}")
    assert path.stat().st_size < 2_000_000
    run = load_run(env, method)
    assert run.cfg.env == env and run.cfg.method == method and run.design.num_joints >= 1
    metrics = evaluate_design(run.policy, run.cfg, run.design, episodes=1)
    assert np.isfinite(metrics["reward"]) and np.isfinite(metrics["distance_m"])


def test_evaluate_and_export_take_an_env_name(tmp_path, capsys):
    if not shipped_path("swimmer", "random-search").is_file():
        pytest.skip("no shipped random-search swimmer")
    assert main(["design", "evaluate", "swimmer", "--method", "random-search", "--json", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env"] == "swimmer" and out["method"] == "random-search" and out["num_joints"] >= 1
    assert main(["design", "export", "swimmer", "-o", str(tmp_path / "b.xml")]) == 0
    assert (tmp_path / "b.xml").read_text().startswith("<mujoco")
