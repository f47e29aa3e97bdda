"""No future frame ever reaches a forecaster's input, neither at scoring nor at plotting."""

from __future__ import annotations

import numpy as np
import torch

from anima.traj.batching import collate
from anima.traj.data import Window, load_folder
from anima.traj.inference import Forecast, evaluate
from anima.traj.model import AgentFormer
from tests.traj.conftest import TINY


class Recorder:
    """A forecaster that records what it was given and forecasts from the model under test."""

    def __init__(self, inner):
        self.inner, self.inputs, self.outputs = inner, [], []

    def __call__(self, obs, valid, k):
        self.inputs.append((obs.clone(), valid.clone()))
        out = self.inner(obs, valid, k)
        self.outputs.append(out.clone())
        return out


def _poisoned(w: Window, value: float) -> Window:
    return Window(w.source, w.start_frame, w.agent_ids, w.obs.copy(), np.full_like(w.fut, value))


def test_forecaster_sees_only_observed_frames(synthetic_scene):
    windows = load_folder(synthetic_scene / "eth" / "test")
    torch.manual_seed(0)
    model = Forecast(AgentFormer(TINY), None)
    rec = Recorder(model)
    evaluate(rec, windows, k=3)
    seen = np.concatenate([o[v].numpy() for o, v in rec.inputs])
    expected = np.concatenate([w.obs for w in windows])
    assert seen.shape[1] == 8
    np.testing.assert_array_equal(np.sort(seen.reshape(len(seen), -1), axis=0),
                                  np.sort(expected.reshape(len(expected), -1), axis=0))
    # forecasts do not depend on the future at all: poison it (huge values) and forecast again
    rec2 = Recorder(Forecast(model.model, None))  # a fresh forecaster repeats the same noise
    evaluate(rec2, [_poisoned(w, 1e6) for w in windows], k=3)
    for a, b in zip(rec.outputs, rec2.outputs, strict=True):
        assert torch.equal(a, b)


def test_inference_collate_never_reads_the_future(synthetic_scene):
    w = load_folder(synthetic_scene / "eth" / "test")[0]
    batch = collate([_poisoned(w, np.nan)], with_future=False)
    assert batch.fut.shape[2] == 0 and torch.isfinite(batch.obs).all()
    np.testing.assert_array_equal(batch.obs[0].numpy(), w.obs)
