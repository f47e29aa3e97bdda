"""Issue 11: the validation split, the checks that samplers use their context and the CVAE its latent,
the authors' decoder option, and the validation-chosen checkpoint (all synthetic and fast)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.forecast.config import MODEL_DEFAULTS, TrainConfig
from anima.forecast.cvae import CVAEArch, MotionCVAE
from anima.forecast.data import DatasetSpec, build_motion_data, carve_validation
from anima.forecast.dlow import DLowArch, DLowQNet
from anima.forecast.dsf import DSFArch, DSFNet
from anima.forecast.evaluate import context_spread, posterior_usage
from anima.forecast.models import Forecaster, resolve_checkpoint
from anima.forecast.train import train

SPEC = DatasetSpec("humaneva", 30.0, 4, 6, ("root", "a", "b", "c"), (-1, 0, 1, 2))
SMALL = {"nz": 8, "hidden": 16, "windows_per_epoch": 16, "batch_size": 8, "num_samples": 4, "val_windows": 6}


def _frames(t: int, offset: float) -> np.ndarray:
    """A [t, 9] sequence whose value at frame f is offset + f (so frames are identifiable)."""
    return (offset + np.arange(t, dtype=np.float32))[:, None].repeat(9, axis=1)


def test_validation_is_the_tail_of_long_training_sequences_and_never_overlaps():
    long, short = _frames(40, 0.0), _frames(15, 1000.0)  # t_total = 10: 40 >= 2 windows, 15 is not
    head, tail = carve_validation(SPEC, {"long": long, "short": short})
    assert head["short"] is short and "short" not in tail  # too short to split: stays in train
    first, val = tail["long"]
    assert first == 30 and len(val) == 10 and len(head["long"]) == 30  # max(t_total, 25% of 40) = 10
    data = build_motion_data(SPEC, {"long": long, "short": short}, {"t": _frames(20, 5000.0)})
    train_frames = {float(v) for seq in data.train for v in seq[:, 0]}
    val_frames = {float(v) for v in data.val_windows[:, :, 0].ravel()}
    assert val_frames == set(range(30, 40)) and not train_frames & val_frames
    assert data.val_names == ["long @30"]
    assert data.test_windows.shape[0] == 3  # the test split is untouched (starts 0, 4, 8)


def test_validation_windows_use_the_validation_stride():
    _, tail = carve_validation(SPEC, {"s": _frames(100, 0.0)})
    data = build_motion_data(SPEC, {"s": _frames(100, 0.0)}, {})
    # tail = frames 75..99 (25 frames), windows of 10 every 5 frames: starts 75, 80, 85, 90
    assert tail["s"][0] == 75 and data.val_names == ["s @75", "s @80", "s @85", "s @90"]


def _blind(net: torch.nn.Module, head_names: tuple[str, ...]) -> torch.nn.Module:
    with torch.no_grad():
        for name in head_names:
            getattr(net, name).weight.zero_()  # outputs = biases: the same codes for every context
    return net


@pytest.mark.parametrize("model", ["dlow", "dsf"])
def test_sampler_codes_vary_with_the_context(model):
    torch.manual_seed(0)
    if model == "dlow":
        net, heads = DLowQNet(DLowArch(9, nz=8, k=5, hidden=16, mlp=(32,))), ("head_a", "head_b")
    else:
        net, heads = DSFNet(DSFArch(9, nz=8, n=5, hidden=16, mlp=(32,))), ("head",)
    fc = Forecaster.__new__(Forecaster)
    fc.model, fc.net = model, net
    past = torch.randn(16, 4, 9)
    spread = context_spread(fc, past)
    assert spread["across_contexts"] > 0.02 * spread["across_maps"] > 0  # shipped (issue 11): ~1e-5 of it
    # the check catches the defect of the old shipped samplers: codes that ignore the context
    fc.net = _blind(net, heads)
    blind = context_spread(fc, past)
    assert blind["across_contexts"] < 1e-6 and blind["across_maps"] > 0.1


def test_posterior_usage_on_a_hand_example():
    torch.manual_seed(0)
    cvae = MotionCVAE(CVAEArch(9, nz=8, hidden=16, mlp=(24,), dec_mlp=(20,), residual=False))
    windows = np.random.default_rng(0).normal(size=(12, 10, 9)).astype(np.float32)
    with torch.no_grad():
        for head in (cvae.post_mu, cvae.post_logvar):
            head.weight.zero_()
            head.bias.zero_()
        cvae.post_mu.bias[:3] = 2.0  # mu = (2, 2, 2, 0, ...), sigma = 1 for every window
    usage = posterior_usage(cvae, windows, t_his=4)
    assert usage["posterior_kl"] == pytest.approx(0.5 * 3 * 4.0)  # 0.5 * sum mu^2
    assert usage["active_dims"] == 0  # the code is the same for every window: nothing is carried
    with torch.no_grad():
        cvae.post_mu.weight[5] = 1.0  # dimension 5 now follows the input
    assert posterior_usage(cvae, windows, t_his=4)["active_dims"] == 1


def test_sampler_defaults_follow_the_fix():
    for model in ("dlow", "dsf"):
        assert 1e-4 <= MODEL_DEFAULTS[model]["lr"] <= 2e-4
    assert min(TrainConfig().sampler_mlp) >= 256


def _data():
    rng = np.random.default_rng(0)
    t = np.arange(60)[:, None] / 10.0
    seqs = {f"s{i}": (np.sin(t + i + np.arange(9)) + 0.01 * rng.normal(size=(60, 9))).astype(np.float32)
            for i in range(4)}
    return build_motion_data(SPEC, dict(list(seqs.items())[:3]), dict(list(seqs.items())[3:]))


def test_authors_decoder_validation_log_and_best_checkpoint(tmp_path):
    data = _data()
    assert len(data.val_windows) > 0
    cvae_dir = tmp_path / "cvae"
    cfg = TrainConfig(model="cvae", epochs=2, val_every=1, dec_mlp=(30, 20), residual=False, **SMALL)
    train(cfg, cvae_dir, data=data)
    fc = Forecaster.load(cvae_dir)
    assert fc.cvae.arch.dec_mlp == (30, 20) and fc.cvae.arch.residual is False
    log = [json.loads(line) for line in (cvae_dir / "log.jsonl").read_text().splitlines()]
    assert {"val_loss", "val_apd", "val_ade", "val_posterior_kl", "val_active_dims"} <= set(log[0])
    best = min(log, key=lambda r: r["val_loss"])
    assert resolve_checkpoint(cvae_dir).name == "best.pt"
    assert load_checkpoint(cvae_dir / "best.pt")["epoch"] == best["epoch"]
    dlow_dir = tmp_path / "dlow"
    train(TrainConfig(model="dlow", epochs=1, cvae=str(cvae_dir), sampler_mlp=(32,), **SMALL), dlow_dir, data=data)
    record = json.loads((dlow_dir / "log.jsonl").read_text().splitlines()[0])
    assert record["val_codes_across_contexts"] > 0.02 * record["val_codes_across_maps"] and record["val_apd"] > 0
