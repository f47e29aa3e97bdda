"""Chained kappa segments as cmu08 qpos: seams continue the motion, seeds give different motion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from anima.forecast.cvae import CVAEArch
from anima.synthesize.checkpoints import FORMAT, Predictor
from anima.synthesize.data import FUTURE, PAST
from anima.synthesize.features import NUM_ROOT, qpos_features
from anima.synthesize.kinematic import kinematic_rollout, next_segment
from anima.synthesize.models import Kappa
from tests.synthesize.test_features import FPS, _clip

DIM = NUM_ROOT + 32


def _predictor(decoder_scale: float = 0.0) -> Predictor:
    torch.manual_seed(0)
    model = Kappa(CVAEArch(DIM, nz=4, hidden=8, mlp=(8,), dec_mlp=(8,)))
    with torch.no_grad():
        model.cvae.dec_head.weight.normal_(0, decoder_scale)
    payload = {"format": FORMAT, "model": "kappa", "protocol": "mix", "arch": dataclasses.asdict(model.arch),
               "state": model.state_dict(),
               "normalizer": {"mean": [0.0] * DIM, "std": [1.0] * DIM}}
    return Predictor(payload)


def _start() -> np.ndarray:
    clip = _clip(frames=PAST + 1)
    return np.concatenate([clip.root_pos, clip.root_quat, clip.angles], axis=1)


def test_an_untrained_kappa_holds_the_last_features_so_the_walk_goes_on():
    start = _start()
    feats, qpos = next_segment(_predictor(), start)  # the residual decoder starts at "no change"
    last = qpos_features(start, FPS)[-1]
    np.testing.assert_allclose(feats, np.repeat(last[None], FUTURE, 0), atol=1e-5)
    steps = np.linalg.norm(np.diff(np.concatenate([start[-1:, :2], qpos[:, :2]]), axis=0), axis=1)
    np.testing.assert_allclose(steps, 1.2 / FPS, atol=1e-5)  # 1.2 m/s, from the last frame on, no jump


def test_rollout_chains_segments_and_seeds_change_the_motion():
    predictor = _predictor(decoder_scale=0.3)
    a = kinematic_rollout(predictor, _start(), segments=2, seed=0)
    assert a.shape == (2 * FUTURE, 7 + 32) and np.all(np.isfinite(a))
    np.testing.assert_allclose(a, kinematic_rollout(predictor, _start(), segments=2, seed=0))
    b = kinematic_rollout(predictor, _start(), segments=2, seed=1)
    assert np.abs(a[:, 7:] - b[:, 7:]).max() > 1e-3
    first, _ = next_segment(predictor, _start(), torch.Generator().manual_seed(0))
    np.testing.assert_allclose(a[:FUTURE, 7:], first[:, NUM_ROOT:], atol=1e-5)
    with pytest.raises(ValueError, match="31 frames"):
        next_segment(predictor, _start()[1:])
