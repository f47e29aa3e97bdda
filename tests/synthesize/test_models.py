"""kappa and the baselines: shapes, latents matter, rollouts feed their own outputs, the acLSTM schedule."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from anima.synthesize.config import TrainConfig
from anima.synthesize.data import FUTURE, PAST
from anima.synthesize.models import ACLSTM, ERD, build_model, default_arch

DIM = 10
CFG = TrainConfig(hidden=16, nz=4, aclstm_hidden=12, aclstm_layers=2)


def _model(name: str, cfg: TrainConfig = CFG):
    torch.manual_seed(0)
    return build_model(name, default_arch(name, DIM, cfg))


def _window(batch: int = 3) -> torch.Tensor:
    torch.manual_seed(1)
    return torch.randn(batch, PAST + FUTURE, DIM).cumsum(dim=1) * 0.1


@pytest.mark.parametrize("name", ["kappa", "erd", "aclstm"])
def test_forecast_shapes_and_a_finite_loss(name):
    model = _model(name)
    window = _window()
    out = model.forecast(window[:, :PAST], 4, torch.Generator().manual_seed(0))
    assert out.shape == (3, 4, FUTURE, DIM)
    loss, _ = model.loss(window, CFG)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    assert all(p.grad is not None for p in model.parameters() if p.requires_grad)


def test_kappa_samples_differ_by_latent_and_match_decode():
    model = _model("kappa")
    with torch.no_grad():  # a trained decoder reads z; make this one do so too
        model.cvae.dec_head.weight.normal_(0, 0.5)
    past = _window()[:, :PAST]
    out = model.forecast(past, 3, torch.Generator().manual_seed(5))
    assert (out[:, 0] - out[:, 1]).abs().max() > 1e-3
    z = torch.randn(3, 3, CFG.nz, generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        torch.testing.assert_close(model.decode(past, z), out)


@pytest.mark.parametrize("name", ["erd", "aclstm"])
def test_baselines_are_deterministic_and_roll_out_on_their_own_outputs(name):
    model = _model(name)
    past = _window()[:, :PAST]
    out = model.forecast(past, 2)
    torch.testing.assert_close(out[:, 0], out[:, 1])
    with torch.no_grad():  # by hand: read the past, then feed every prediction back in
        state = model.initial_state(3, past)
        for t in range(PAST):
            pred, state = model.step(past[:, t], state)
        manual = [pred]
        for _ in range(FUTURE - 1):
            pred, state = model.step(pred, state)
            manual.append(pred)
    torch.testing.assert_close(out[:, 0], torch.stack(manual, dim=1))
    changed = past.clone()
    changed[:, -1] += 1.0
    assert (model.forecast(changed, 1) - out[:, :1]).abs().max() > 1e-4


def test_erd_teacher_forcing_loss_is_next_frame_mse():
    model: ERD = _model("erd")
    window = _window()
    loss, _ = model.loss(window, CFG)
    state = model.initial_state(3, window)
    preds = []
    for t in range(window.shape[1] - 1):
        pred, state = model.step(window[:, t], state)
        preds.append(pred)
    torch.testing.assert_close(loss, (torch.stack(preds, 1) - window[:, 1:]).pow(2).mean())


def test_aclstm_schedule_feeds_truth_then_its_own_outputs(monkeypatch):
    model: ACLSTM = _model("aclstm")
    window = _window()
    truth_only = dataclasses.replace(CFG, ac_self=0)
    out, _ = model.lstm(window[:, :-1])
    teacher = (model.readout(out) - window[:, 1:]).pow(2).mean()
    torch.testing.assert_close(model.loss(window, truth_only)[0], teacher)
    seen, step = [], model.step

    def recording_step(x, state):
        pred, state = step(x, state)
        seen.append((x, pred))
        return pred, state

    monkeypatch.setattr(model, "step", recording_step)
    model.loss(window, dataclasses.replace(CFG, ac_truth=5, ac_self=3))
    for t, (x, _) in enumerate(seen):
        expected = window[:, t] if t % 8 < 5 else seen[t - 1][1]
        assert torch.equal(x, expected), f"step {t} read the wrong input"


def test_erd_input_noise_perturbs_only_the_inputs():
    model: ERD = _model("erd")
    window = _window()
    noisy = dataclasses.replace(CFG, erd_noise=0.5)
    clean = model.loss(window, CFG)[0]
    torch.manual_seed(3)
    a = model.loss(window, noisy)[0]
    torch.manual_seed(3)
    assert torch.equal(a, model.loss(window, noisy)[0])  # reproducible from the torch RNG (exact resume)
    assert not torch.isclose(a, clean)
    torch.manual_seed(3)
    inputs = window[:, :-1] + 0.5 * torch.randn_like(window[:, :-1])
    out, _ = model.lstm(model.encoder(inputs))
    torch.testing.assert_close(a, (model.decoder(out) - window[:, 1:]).pow(2).mean())  # targets stay clean
