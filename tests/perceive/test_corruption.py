"""Detector-like corruption: seeded, the documented noise, drops and bursts, and a clean variant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anima.errors import ConfigError
from anima.perceive.corruption import CorruptionConfig, burst_mask, clean, corrupt, keyed_rng


@pytest.fixture
def keypoints() -> np.ndarray:
    return np.random.default_rng(0).uniform(100.0, 500.0, (3000, 15, 2))


def test_same_key_same_output_other_key_other_output(keypoints):
    cfg = CorruptionConfig()
    a = corrupt(keypoints, 60.0, keyed_rng(0, "Validate/S1/Box 1 chunk0/C1"), cfg)
    b = corrupt(keypoints, 60.0, keyed_rng(0, "Validate/S1/Box 1 chunk0/C1"), cfg)
    c = corrupt(keypoints, 60.0, keyed_rng(0, "Validate/S1/Box 1 chunk0/C2"), cfg)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.allclose(a[0], c[0])


def test_pixel_noise_has_the_configured_spread(keypoints):
    cfg = dataclasses.replace(CorruptionConfig(), drop_rate=0.0, burst_rate_hz=0.0, noise_px=4.0)
    noisy, conf = corrupt(keypoints, 60.0, keyed_rng(1, "x"), cfg)
    assert np.std(noisy - keypoints) == pytest.approx(4.0, rel=0.02)
    assert conf.min() >= 0.7 and conf.max() <= 1.0


def test_dropped_joints_have_confidence_zero_at_the_origin(keypoints):
    cfg = dataclasses.replace(CorruptionConfig(), drop_rate=0.2)
    noisy, conf = corrupt(keypoints, 60.0, keyed_rng(2, "x"), cfg)
    dropped = conf == 0
    assert dropped.mean() == pytest.approx(0.2, abs=0.01)
    assert np.all(noisy[dropped] == 0.0)
    assert np.all(noisy[~dropped] > 50.0)


def test_bursts_have_the_configured_rate_and_lengths():
    cfg = dataclasses.replace(CorruptionConfig(), burst_rate_hz=1.0, burst_frames=(4, 4), burst_joints=1)
    mask = burst_mask(60000, 15, 60.0, np.random.default_rng(3), cfg)
    starts = (mask[1:] & ~mask[:-1]).sum() + mask[0].sum()
    assert starts / 1000.0 == pytest.approx(1.0, rel=0.1)  # one burst per second over 1000 s
    assert mask.sum() / starts == pytest.approx(4.0, rel=0.05)  # each lasts 4 frames (rarely merged)


def test_burst_joints_get_extra_jitter_and_low_confidence(keypoints):
    cfg = dataclasses.replace(CorruptionConfig(), drop_rate=0.0, burst_rate_hz=5.0, noise_px=1.0)
    noisy, conf = corrupt(keypoints, 60.0, keyed_rng(4, "x"), cfg)
    low = conf < 0.65
    err = np.linalg.norm(noisy - keypoints, axis=-1)
    assert low.any() and err[low].mean() > 5 * err[~low].mean()


def test_clean_is_the_input_with_full_confidence(keypoints):
    kp, conf = clean(keypoints)
    np.testing.assert_array_equal(kp, keypoints)
    assert np.all(conf == 1.0)


def test_bad_config_is_refused():
    with pytest.raises(ConfigError):
        CorruptionConfig(drop_rate=1.0)
