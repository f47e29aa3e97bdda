"""A tiny train-and-eval run of both stages (seconds), exact resume, export, and the CLI commands."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.errors import CheckpointError, ConfigError
from anima.traj.__main__ import main as traj_main
from anima.traj.config import TrainConfig
from anima.traj.data import load_folder
from anima.traj.inference import constant_velocity_forecaster, evaluate, load_forecast
from anima.traj.train import export_pretrained, train
from tests.traj.conftest import TINY

FAST = {"epochs": 2, "agents_per_batch": 16, "variety_samples": 3, "num_samples": 4, "train_stride": 2,
        "val_windows": 3, "lr_decay_every": 1}


def _windows(root):
    return {s: load_folder(root / "eth" / s) for s in ("train", "val")}


@pytest.fixture
def trained(tmp_path, synthetic_scene):
    out = tmp_path / "run"
    windows = _windows(synthetic_scene)
    r1 = train(TrainConfig(stage=1, **FAST), TINY, out, windows=windows, progress=False)
    r2 = train(TrainConfig(stage=2, **FAST), TINY, out, windows=windows, progress=False)
    return out, r1, r2, synthetic_scene


def test_train_both_stages_then_evaluate(trained):
    out, r1, r2, root = trained
    assert r1.steps > 0 and r2.steps > 0
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2, 1, 2]
    assert all("val_ade" in r for r in log)
    test = load_folder(root / "eth" / "test")
    for name in ("stage1.ckpt", "stage2.ckpt"):
        score = evaluate(load_forecast(out / name), test, k=4)
        assert score.items == sum(w.num_agents for w in test) and 0 < score.ade <= score.fde < 50
    cv = evaluate(constant_velocity_forecaster, test, k=4)
    assert cv.ade < 0.5  # straight walkers with 2 cm noise: constant velocity is close
    # stage 2 froze the CVAE
    s1, s2 = load_checkpoint(out / "stage1.ckpt"), load_checkpoint(out / "stage2.ckpt")
    for key, v in s1["model"].items():
        assert torch.equal(v, s2["model"][key])


def test_export_is_small_and_loads(trained, tmp_path):
    out, *_ = trained
    dest = export_pretrained(out / "stage2.ckpt", tmp_path / "slim.ckpt")
    fc = load_forecast(dest)
    assert fc.sampler is not None and fc.sampler.k == 4
    assert dest.stat().st_size < (out / "stage2.ckpt").stat().st_size


def test_resume_repeats_the_uninterrupted_run(tmp_path, synthetic_scene):
    windows = _windows(synthetic_scene)
    cfg = TrainConfig(stage=1, **{**FAST, "val_windows": 0, "epochs": 10})
    train(cfg.__class__(**{**asdict(cfg), "max_steps": 5}), TINY, tmp_path / "a", windows=windows, progress=False)
    train(cfg.__class__(**{**asdict(cfg), "max_steps": 2}), TINY, tmp_path / "b", windows=windows, progress=False)
    train(cfg.__class__(**{**asdict(cfg), "max_steps": 5}), TINY, tmp_path / "b", resume=True, windows=windows,
          progress=False)
    a, b = load_checkpoint(tmp_path / "a" / "stage1.ckpt"), load_checkpoint(tmp_path / "b" / "stage1.ckpt")
    assert a["global_step"] == b["global_step"] == 5
    for key, v in a["model"].items():
        torch.testing.assert_close(v, b["model"][key], rtol=0, atol=1e-6)


@pytest.mark.parametrize("stage", [1, 2])
def test_bfloat16_steps_compute_the_same_loss_to_bfloat16_rounding(trained, tmp_path, stage):
    out, _, _, root = trained
    windows = _windows(root)
    losses = {}
    for precision in ("float32", "bfloat16"):
        run = tmp_path / precision
        if stage == 2:  # the same frozen CVAE under both samplers
            run.mkdir()
            (run / "stage1.ckpt").write_bytes((out / "stage1.ckpt").read_bytes())
        cfg = TrainConfig(stage=stage, **{**FAST, "val_windows": 0, "max_steps": 1, "precision": precision})
        losses[precision] = train(cfg, TINY, run, windows=windows, progress=False).last_log["loss"]
    # the autocast really ran (a different rounding), and the loss is the same up to bfloat16 precision
    assert losses["bfloat16"] != losses["float32"]
    assert abs(losses["bfloat16"] - losses["float32"]) < 0.05 * abs(losses["float32"])


def test_unknown_precision_is_a_config_error(tmp_path, synthetic_scene):
    with pytest.raises(ConfigError, match="precision"):
        train(TrainConfig(stage=1, **{**FAST, "precision": "float16"}), TINY, tmp_path / "x",
              windows=_windows(synthetic_scene), progress=False)


def test_stage2_needs_stage1(tmp_path, synthetic_scene):
    with pytest.raises(CheckpointError, match="stage 2 needs"):
        train(TrainConfig(stage=2, **FAST), TINY, tmp_path / "none", windows=_windows(synthetic_scene),
              progress=False)


def test_cli_eval_json_and_plot(trained, tmp_path, capsys):
    out, _, _, root = trained
    assert traj_main(["eval", "--scene", "eth", "--run", str(out), "--samples", "4", "--data",
                      str(root / "eth"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scene"] == "eth" and result["samples"] == 4 and {"ade", "fde"} <= set(result)
    assert traj_main(["eval", "--scene", "eth", "--model", "cv", "--data", str(root / "eth"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ade"] < 0.5
    png = tmp_path / "p.png"
    assert traj_main(["plot", "--scene", "eth", "--run", str(out), "--samples", "4", "--windows", "2",
                      "--data", str(root / "eth"), "-o", str(png)]) == 0
    assert png.stat().st_size > 1000
    assert traj_main(["eval", "--scene", "eth", "--run", str(tmp_path / "missing"), "--data", str(root / "eth")]) == 1
    assert "no such run folder" in capsys.readouterr().err


def test_cli_malformed_file_is_one_line_error(tmp_path, capsys):
    (tmp_path / "test").mkdir()
    bad = tmp_path / "test" / "bad.txt"
    bad.write_text("0 1 1 2\n10 1 1 2\n10 1 3 4\n")
    assert traj_main(["eval", "--scene", "eth", "--model", "cv", "--data", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}:3:" in err[0] and "duplicated" in err[0]


def test_cv_reproduces_protocol_numbers(data_dir, capsys):
    assert traj_main(["eval", "--scene", "eth", "--model", "cv", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["ade"], result["fde"], result["items"]) == (1.0755, 2.2819, 364)  # PROTOCOLS.md 1.075/2.282


@pytest.mark.parametrize("scene", ["eth", "hotel", "univ", "zara1", "zara2"])
def test_shipped_checkpoints_load_and_are_small(scene):
    from anima.traj.commands import resolve_checkpoint

    path = resolve_checkpoint(None, scene)
    assert path.stat().st_size < 4_500_000  # d_model 128 in float16: ~3.3 MB of model, ~0.5 MB of sampler
    fc = load_forecast(path)
    assert fc.sampler is not None and fc.sampler.k == 20


def test_shipped_eth_reproduces_documented_numbers(data_dir, capsys):
    assert traj_main(["eval", "--scene", "eth", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert abs(result["ade"] - 0.6294) < 0.005 and abs(result["fde"] - 1.0756) < 0.01  # docs/results/traj.md
