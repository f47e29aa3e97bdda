"""anima sweep: the grid from the YAML schema, the table, and a real sweep of two tiny runs on Ray."""

from __future__ import annotations

import csv

import pytest

from anima.errors import ConfigError
from anima.sweep import SweepConfig, expand_grid, load_sweep
from anima.sweep.table import markdown_table, write_table

TINY_IMITATE = {"iterations": 1, "steps_per_iteration": 32, "envs_per_worker": 2, "epochs": 1,
                "minibatch_size": 32, "checkpoint_every": 1}


def test_grid_is_configs_x_clips_x_seeds_with_the_variant_over_the_base():
    cfg = SweepConfig(command="imitate", out="sw", seeds=(0, 7), clips=("a/walk.amc", "b/run.amc"),
                      configs={"implicit": {"rfc": "implicit", "iterations": 3}, "none": {"rfc": "none"}},
                      base={"iterations": 5, "policy_lr": 1e-3}, cpus_per_run=2)
    specs = expand_grid(cfg)
    assert [s.name for s in specs] == [
        "implicit-walk-s0", "implicit-walk-s7", "implicit-run-s0", "implicit-run-s7",
        "none-walk-s0", "none-walk-s7", "none-run-s0", "none-run-s7"]
    first, last = specs[0], specs[-1]
    assert first.options == {"num_workers": 2, "iterations": 3, "policy_lr": 1e-3, "rfc": "implicit", "seed": 0}
    assert last.options == {"num_workers": 2, "iterations": 5, "policy_lr": 1e-3, "rfc": "none", "seed": 7}
    assert (last.clip, last.run_dir, last.labels) == (
        "b/run.amc", "sw/none-run-s7", {"run": "none-run-s7", "config": "none", "clip": "b/run.amc", "seed": 7})
    # without clips or configs: one default variant, no clip part in the name; a base num_workers is kept
    plain = expand_grid(SweepConfig(command="design", seeds=(3,), base={"num_workers": 1}, cpus_per_run=4))
    assert [(s.name, s.options["num_workers"]) for s in plain] == [("default-s3", 1)]


def test_bad_sweep_files_fail_naming_the_file(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text("command: imitate\nseedz: [0]\n")
    with pytest.raises(ConfigError, match=r"sweep.yaml.*seedz"):
        load_sweep(path)
    path.write_text("command: design\nclips: [a.amc]\n")
    with pytest.raises(ConfigError, match="design runs take no clips"):
        load_sweep(path)
    path.write_text("command: imitate\nconfigs: {a: [rfc, none]}\n")
    with pytest.raises(ConfigError, match=r"configs\.a must be a mapping"):
        load_sweep(path)
    with pytest.raises(ConfigError, match="share a run name"):
        expand_grid(SweepConfig(command="imitate", clips=("x/walk.amc", "y/walk.amc")))


def test_table_has_every_column_once_and_blank_cells_for_missing_metrics(tmp_path):
    rows = [{"run": "a", "status": "ok", "mpjpe_mm": 41.23456, "frames": 86},
            {"run": "b", "status": "train failed (exit 1)"},
            {"run": "c|d", "status": "ok", "success_rate": 1.0, "mpjpe_mm": 12.0}]
    write_table(tmp_path / "t.csv", rows)
    with open(tmp_path / "t.csv") as f:
        read = list(csv.DictReader(f))
    assert list(read[0]) == ["run", "status", "mpjpe_mm", "frames", "success_rate"]
    assert [r["mpjpe_mm"] for r in read] == ["41.23456", "", "12.0"]
    assert markdown_table(rows).splitlines() == [
        "| run | status | mpjpe_mm | frames | success_rate |",
        "|---|---|---|---|---|",
        "| a | ok | 41.23 | 86 |  |",
        "| b | train failed (exit 1) |  |  |  |",
        "| c\\|d | ok | 12 |  | 1 |",
    ]


@pytest.mark.ray
@pytest.mark.slow
def test_sweep_of_two_tiny_runs_yields_a_two_row_table(tmp_path, capsys):
    pytest.importorskip("ray")
    from anima.cli import main
    from anima.sweep.run import run_one

    out = tmp_path / "out"
    (tmp_path / "sweep.yaml").write_text(
        f"command: imitate\nout: {out}\nseeds: [0, 1]\nbase: {TINY_IMITATE}\neval_args: [--episodes, '1']\n")
    assert main(["sweep", str(tmp_path / "sweep.yaml")]) == 0
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["run"], r["seed"], r["status"]) for r in rows] == [("default-s0", "0", "ok"), ("default-s1", "1", "ok")]
    for r in rows:  # each run is a normal run folder, evaluated from its own checkpoint
        assert (out / r["run"] / "checkpoint.pt").is_file() and (out / r["run"] / "imitate.yaml").is_file()
        assert int(r["iterations"]) == 1 and float(r["mpjpe_mm"]) > 0
    assert rows[0]["return"] != rows[1]["return"]  # the seeds differ, so do the policies
    printed = capsys.readouterr().out
    assert "| run | config | clip | seed | status |" in printed
    # the same grid point again: taken from its evaluation.json, not re-trained
    spec = expand_grid(load_sweep(tmp_path / "sweep.yaml"))[0]
    assert run_one(spec)["status"] == "ok (earlier run)"
