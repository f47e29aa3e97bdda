"""Running normaliser: merged partial statistics equal numpy over the concatenated data."""

from __future__ import annotations

import numpy as np
import torch

from anima.rl.normalize import ObsNormalizer, RunningMeanStd


def test_update_and_merge_match_numpy():
    rng = np.random.default_rng(0)
    batches = [
        rng.normal(loc=3.0, scale=s, size=(n, 4)) for n, s in [(1, 1.0), (50, 2.0), (7, 0.5), (300, 4.0)]
    ]
    a, b = RunningMeanStd(4), RunningMeanStd(4)  # two "workers"
    a.update(batches[0])
    a.update(batches[1])
    b.update(batches[2])
    b.update(batches[3])
    total = RunningMeanStd(4)
    total.merge(a)
    total.merge(b)
    data = np.concatenate(batches)
    np.testing.assert_allclose(total.mean, data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(total.var, data.var(0), rtol=1e-10)
    assert total.count == len(data)
    z = total.normalize(data)
    assert z.dtype == np.float32
    np.testing.assert_allclose(z, np.clip((data - data.mean(0)) / data.std(0), -5, 5), rtol=1e-5, atol=1e-5)


def test_identity_before_data_and_clip():
    rms = RunningMeanStd(2, clip=2.0)
    np.testing.assert_allclose(rms.normalize(np.array([[0.5, -9.0]])), [[0.5, -2.0]], atol=1e-6)


def test_float64_stats_survive_large_offsets():
    rms = RunningMeanStd(1)
    for _ in range(20):
        rms.update(np.full((1000, 1), 1e6) + np.arange(1000).reshape(-1, 1) % 2)
    assert abs(rms.var[0] - 0.25) < 1e-6


def test_torch_module_state_dict_round_trip():
    rng = np.random.default_rng(1)
    norm = ObsNormalizer(3, clip=4.0)
    x = rng.normal(2.0, 3.0, size=(100, 3))
    norm.update(x)
    other = ObsNormalizer(3)
    other.load_state_dict(norm.state_dict())
    assert other.rms.count == 100 and other.rms.clip == 4.0
    t = torch.from_numpy(x.astype(np.float32))
    out = other(t)
    assert out.dtype == torch.float32
    np.testing.assert_allclose(out.numpy(), norm.rms.normalize(x), atol=1e-5)
    off = ObsNormalizer(3, enabled=False)
    off.update(x)
    assert torch.equal(off(t), t)
