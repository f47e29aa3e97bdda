"""Tiny training runs on synthetic clips: checkpoints, validation-picked best, exact resume, eval CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from anima.synthesize.checkpoints import Predictor, shipped_payload
from anima.synthesize.config import TrainConfig
from anima.synthesize.data import Clip, Normalizer, SynthData
from anima.synthesize.evaluate import score_windows
from anima.synthesize.train import train

SMALL = {"hidden": 8, "nz": 4, "aclstm_hidden": 8, "aclstm_layers": 1, "batch_size": 4, "val_every": 2,
         "val_windows": 4, "val_samples": 2}
NAMES = tuple(f"f{i}" for i in range(8))


def _clip(name: str, seed: int, frames: int = 110) -> Clip:
    t = np.arange(frames)[:, None] / 10.0
    rng = np.random.default_rng(seed)
    feats = np.sin(t + seed + np.arange(len(NAMES))) + 0.01 * rng.normal(size=(frames, len(NAMES)))
    return Clip(name, feats.astype(np.float32), np.zeros(3), 0.0)


def _data(protocol: str = "mix") -> SynthData:
    clips = {"train": [_clip(f"1_{i}", i) for i in range(3)], "val": [_clip("2_1", 7)], "test": [_clip("3_1", 9)]}
    return SynthData(protocol, NAMES, clips, Normalizer.fit(clips["train"]))


@pytest.mark.parametrize("model", ["kappa", "erd", "aclstm"])
def test_training_logs_checkpoints_and_keeps_the_best_validation_model(tmp_path, model):
    result = train(TrainConfig(model=model, steps=6, **SMALL), tmp_path, data=_data())
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [2, 4, 6] and result.steps == 6
    best = min(log, key=lambda r: r["val_mae"])
    assert result.best_val_mae == pytest.approx(best["val_mae"])
    picked = Predictor.load(tmp_path)  # the run's model is best.pt
    assert picked.payload["step"] == best["step"]
    again = score_windows(picked, _data().val_windows, samples=2, seed=0)
    assert again["mae"] == pytest.approx(best["val_mae"], rel=1e-5)  # the validation score is reproducible


@pytest.mark.parametrize("model", ["kappa", "aclstm"])
def test_resume_continues_exactly(tmp_path, model):
    cfg = TrainConfig(model=model, steps=6, **SMALL)
    train(cfg, tmp_path / "straight", data=_data())
    first = train(TrainConfig(model=model, steps=6, minutes=1e-9, **SMALL), tmp_path / "split", data=_data())
    assert first.steps == 1  # stopped by the CPU budget after one step, as if killed there
    train(cfg, tmp_path / "split", resume=True, data=_data())
    a = Predictor.load(tmp_path / "straight" / "checkpoint.pt").model.state_dict()
    b = Predictor.load(tmp_path / "split" / "checkpoint.pt").model.state_dict()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


def test_resume_refuses_another_model_and_a_missing_run(tmp_path):
    train(TrainConfig(model="erd", steps=2, **SMALL), tmp_path / "erd", data=_data())
    from anima.errors import ConfigError

    with pytest.raises(ConfigError, match="erd"):
        train(TrainConfig(model="aclstm", steps=4, **SMALL), tmp_path / "erd", resume=True, data=_data())
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(TrainConfig(model="erd", steps=4, **SMALL), tmp_path / "none", resume=True, data=_data())
    with pytest.raises(ConfigError, match="protocol"):
        train(TrainConfig(protocol="cross", model="erd", steps=2, **SMALL), tmp_path / "x", data=_data("mix"))


def test_shipped_copy_predicts_like_the_run(tmp_path):
    from anima.checkpoint import save_checkpoint

    train(TrainConfig(model="kappa", steps=4, **SMALL), tmp_path, data=_data())
    full = Predictor.load(tmp_path)
    save_checkpoint(tmp_path / "small.pt", shipped_payload(full.payload))
    small = Predictor.load(tmp_path / "small.pt")
    assert "optimizer" not in small.payload
    past = _data().test_windows[:, :30]
    a = full.forecast(past, 3, torch.Generator().manual_seed(1))
    b = small.forecast(past, 3, torch.Generator().manual_seed(1))
    np.testing.assert_allclose(a, b, atol=2e-2)  # float16 weights


def test_eval_cli_prints_one_object_keyed_by_method(data_dir, capsys):
    from anima.synthesize.checkpoints import shipped_path
    from anima.synthesize.commands import main

    if not all(shipped_path("cross", m).is_file() for m in ("kappa", "erd", "aclstm")):
        pytest.skip("no shipped synthesis weights")
    assert main(["eval", "--protocol", "cross", "--json", "--windows", "1"]) == 0  # tracked rows: 3 x 10 x 90 steps
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"kappa", "erd", "aclstm", "anima", "no_resforce", "no_addact"}
    assert all(set(v) >= {"mae", "fae"} for v in out.values())
    assert out["kappa"]["apd"] > 0 and out["erd"]["apd"] == 0 and out["anima"]["tracked"] == 10
    assert main(["eval", "--protocol", "cross", "--json", "--windows", "1", "--no-physics"]) == 0
    assert set(json.loads(capsys.readouterr().out)) == {"kappa", "erd", "aclstm"}
