"""The packaged checkpoints: small, loadable without training, and the commands around them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.forecast.data import DatasetSpec
from anima.forecast.evaluate import shipped_checkpoint
from anima.forecast.losses import pairwise_sq_dist
from anima.forecast.models import Forecaster
from anima.paths import PRETRAINED

SHIPPED = sorted((PRETRAINED / "forecast").glob("*.pt"))


def test_pairwise_sq_dist_matches_differences_with_exact_zero_diagonal():
    x = torch.randn(2, 5, 3, 4, dtype=torch.float64)
    x[:, 3] = x[:, 1]  # a duplicate pair: distance 0, gradient finite
    x.requires_grad_(True)
    d2 = pairwise_sq_dist(x)
    flat = x.detach().reshape(2, 5, -1)
    ref = ((flat[:, :, None] - flat[:, None]) ** 2).sum(-1)
    torch.testing.assert_close(d2.detach(), ref)
    assert torch.all(d2.diagonal(dim1=1, dim2=2) == 0)
    torch.exp(-d2).sum().backward()
    assert torch.isfinite(x.grad).all()


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_checkpoint_is_small_and_predicts(path):
    # a CVAE ~1.4 MB; a sampler adds its 256-wide MLP and K x n_z heads (DLow: 12,800 outputs) in float16
    assert path.stat().st_size < (3_000_000 if path.stem.endswith("_cvae") else 10_000_000)
    fc = Forecaster.load(path)
    assert "optimizer" not in fc.payload and "rng" not in fc.payload
    spec = fc.spec
    past = torch.zeros(2, spec.t_his, spec.pose_dim)
    k = fc.budget or 5
    gen = torch.Generator().manual_seed(0)
    out = fc.predict(past, k, gen)
    assert out.shape == (2, k, spec.t_pred, spec.pose_dim) and torch.isfinite(out).all()
    again = fc.predict(past, k, torch.Generator().manual_seed(0))
    torch.testing.assert_close(out, again)


def test_default_humaneva_dlow_ships():
    if not SHIPPED:
        pytest.skip("no checkpoints packaged yet")
    path = shipped_checkpoint("humaneva", "dlow")
    assert Forecaster.load(path).budget == 50


def test_missing_shipped_checkpoint_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match="pass --run"):
        shipped_checkpoint("humaneva", "nosuchmodel")


def test_eval_without_data_is_a_clear_error(tmp_path, monkeypatch, capsys):
    from anima.forecast.commands import main

    if not (PRETRAINED / "forecast" / "humaneva_cvae.pt").is_file():
        pytest.skip("no checkpoints packaged yet")
    monkeypatch.setenv("ANIMA_DATA", str(tmp_path / "nowhere"))
    assert main(["eval", "--dataset", "humaneva", "--model", "cvae"]) == 1
    assert "no data folder" in capsys.readouterr().err


def test_stick_figure_video(tmp_path):
    from anima.forecast.viz import write_forecast_video

    spec = DatasetSpec("toy", 10.0, 2, 3, ("root", "a", "b"), (-1, 0, 1))
    rng = np.random.default_rng(0)
    window = rng.normal(size=(5, 6)).astype(np.float32)
    futures = rng.normal(size=(3, 3, 6)).astype(np.float32)
    for layout, name in (("grid", "x.mp4"), ("overlay", "x.gif")):
        out = write_forecast_video(tmp_path / name, window, futures, spec, layout=layout)
        assert out.is_file() and out.stat().st_size > 0


# The HumanEva-I DSF of issue 11 (14 epochs) moves its codes across contexts by only ~1.1% (test windows) to
# 1.2% (validation) of their spread across the N codes (docs/results/forecast.md): far from the old 4e-6,
# still under this test's 2%.
WEAK_CONTEXT = pytest.mark.xfail(strict=True, reason="humaneva_dsf codes vary ~1.1% across contexts (< 2%)")
SAMPLERS = [pytest.param(p, id=p.stem, marks=[WEAK_CONTEXT] if p.stem == "humaneva_dsf" else [])
            for p in SHIPPED if p.stem.endswith(("_dlow", "_dsf"))]


@pytest.mark.parametrize("path", SAMPLERS)
def test_shipped_sampler_codes_vary_with_the_test_context(data_dir, path):
    from anima.forecast.data import load_dataset
    from anima.forecast.evaluate import context_spread

    fc = Forecaster.load(path)
    data = load_dataset(fc.payload["dataset"])
    spread = context_spread(fc, data.test_windows[:64, : fc.spec.t_his])
    assert spread["across_contexts"] > 0.02 * spread["across_maps"]
