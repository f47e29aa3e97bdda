"""The shipped pretrained designs: small, loadable by env name, and runnable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anima.cli import main
from anima.design.envs import env_names
from anima.design.runs import SHIPPED_DIR, load_run
from anima.design.train import evaluate_design


@pytest.mark.parametrize("env", env_names())
def test_shipped_design_loads_by_env_name(env):
    path = SHIPPED_DIR / f"{env}.pt"
    if not path.is_file():
        pytest.skip(f"no shipped design for {env}")
    assert path.stat().st_size < 2_000_000
    run = load_run(env)
    assert run.cfg.env == env and run.design.num_joints >= 1
    metrics = evaluate_design(run.policy, run.cfg, run.design, episodes=1)
    assert np.isfinite(metrics["reward"])


def test_evaluate_and_export_take_an_env_name(tmp_path, capsys):
    if not (SHIPPED_DIR / "swimmer.pt").is_file():
        pytest.skip("no shipped swimmer")
    assert main(["design", "evaluate", "swimmer", "--json", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env"] == "swimmer" and out["num_joints"] >= 1
    assert main(["design", "export", "swimmer", "-o", str(tmp_path / "b.xml")]) == 0
    assert (tmp_path / "b.xml").read_text().startswith("<mujoco")
