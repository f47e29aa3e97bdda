"""Tiny end-to-end runs (seconds): train cvae -> dsf/dlow over it, resume, evaluate, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from anima.forecast.config import TrainConfig
from anima.forecast.data import DatasetSpec, build_motion_data
from anima.forecast.evaluate import evaluate
from anima.forecast.models import Forecaster
from anima.forecast.train import train

SPEC = DatasetSpec("humaneva", 30.0, 4, 6, ("root", "a", "b", "c"), (-1, 0, 1, 2))
SMALL = {"nz": 8, "hidden": 16, "windows_per_epoch": 16, "batch_size": 8, "num_samples": 4}


def _data():
    rng = np.random.default_rng(0)
    t = np.arange(60)[:, None] / 10.0
    seqs = {
        f"s{i}": (np.sin(t + i + np.arange(9)) + 0.01 * rng.normal(size=(60, 9))).astype(np.float32) for i in range(4)
    }
    return build_motion_data(SPEC, dict(list(seqs.items())[:3]), dict(list(seqs.items())[3:]))


@pytest.fixture(scope="module")
def cvae_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cvae")
    train(TrainConfig(model="cvae", epochs=2, **SMALL), out, data=_data())
    return out


def test_cvae_trains_and_logs(cvae_run):
    log = [json.loads(line) for line in (cvae_run / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2]
    assert all(np.isfinite(r["loss"]) for r in log)


def test_resume_continues_identically(tmp_path):
    data = _data()
    cfg = TrainConfig(model="cvae", epochs=3, **SMALL)
    train(cfg, tmp_path / "straight", data=data)
    # the same run stopped after its first epoch (as if killed), then resumed to the end
    first = train(TrainConfig(model="cvae", epochs=3, max_minutes=1e-9, **SMALL), tmp_path / "split", data=data)
    assert first.epochs_done == 1
    res = train(cfg, tmp_path / "split", resume=True, data=data)
    assert res.epochs_done == 3
    a = Forecaster.load(tmp_path / "straight" / "checkpoint.pt").cvae.state_dict()
    b = Forecaster.load(tmp_path / "split" / "checkpoint.pt").cvae.state_dict()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


@pytest.mark.parametrize("model", ["dlow", "dsf"])
def test_sampler_trains_over_frozen_cvae_and_evaluates(cvae_run, tmp_path, model):
    data = _data()
    res = train(TrainConfig(model=model, epochs=1, cvae=str(cvae_run), **SMALL), tmp_path, data=data)
    assert np.isfinite(res.last["loss"])
    fc = Forecaster.load(tmp_path)
    frozen = Forecaster.load(cvae_run).cvae.state_dict()
    for key, val in fc.cvae.state_dict().items():  # the CVAE did not move
        torch.testing.assert_close(val, frozen[key])
    out = evaluate(fc, data, k=4, seed=0)
    assert set(out.metrics) == {"apd", "ade", "fde", "mmade", "mmfde"}
    assert out.metrics["apd"] > 0
    again = evaluate(fc, data, k=4, seed=0)
    assert again.metrics == out.metrics
    with pytest.raises(ValueError, match="exactly 4 samples"):
        evaluate(fc, data, k=5)
    if model == "dsf":
        picks = fc.dsf_select(data.test_windows[:2, :4], omega=3.0)
        assert len(picks) == 2 and all(len(p) >= 1 for p in picks)


def test_cli_dispatcher_lists_forecast():
    try:
        from anima.cli import build_parser

        text = build_parser().format_help()
    except ModuleNotFoundError as exc:  # a sibling command module is mid-construction
        pytest.skip(f"anima.cli cannot load another command group: {exc}")
    assert "forecast" in text


def test_cli_train_eval_on_humaneva(data_dir, tmp_path, capsys):
    from anima.forecast.commands import main

    run = tmp_path / "run"
    small = ["--epochs", "1", "--windows-per-epoch", "8", "--batch-size", "8", "--hidden", "16", "--nz", "8"]
    assert main(["train", "--model", "cvae", *small, "--out", str(run)]) == 0
    assert (run / "checkpoint.pt").is_file() and (run / "log.jsonl").is_file()
    capsys.readouterr()
    rc = main(["eval", "--dataset", "humaneva", "--model", "cvae", "--run", str(run), "--samples", "3", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"apd", "ade", "fde", "mmade", "mmfde"} <= set(out) and out["windows"] == 190
    # a dlow request on a cvae checkpoint is refused with a clear message, not a traceback
    assert main(["eval", "--model", "dlow", "--run", str(run)]) == 1
    assert "not humaneva dlow" in capsys.readouterr().err
    # --resume continues the run's own settings for one more epoch
    assert main(["train", "--out", str(run), "--resume", "--epochs", "2"]) == 0
    log = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2]
