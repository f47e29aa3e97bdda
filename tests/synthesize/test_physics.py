"""kappa's forecasts as tracked references: exact plumbing with a perfect tracker, then the shipped tracker."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.synthesize.checkpoints import Predictor, joint_angles, shipped_path
from anima.synthesize.data import FUTURE, PAST
from anima.synthesize.evaluate import score_windows
from anima.synthesize.features import clip_features, qpos_features, wrap_angle
from anima.synthesize.kinematic import kinematic_rollout
from anima.synthesize.physics import (
    PHYSICS_ROWS,
    forecast_motion,
    qpos_motion,
    score_tracked,
    simulated_angles,
    tracked_window,
)
from anima.track.follow import FollowedMotion
from tests.synthesize.test_features import _clip


def _qpos(motion) -> np.ndarray:
    return np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)


def _perfect(motion) -> FollowedMotion:
    """A tracker that follows every reference exactly: the simulation is the reference."""
    q = _qpos(motion)
    return FollowedMotion(q, np.zeros((len(q), 1, 3)), np.zeros((len(q), 1, 3)), q, [], 0.0, np.zeros(q.shape[1] - 1))


def test_a_window_becomes_its_clip_again_from_the_origin():
    clip = _clip(frames=PAST + FUTURE + 1, yaw0=0.0)  # frame 0 at the origin, facing +x
    feats = clip_features(clip)
    qpos = forecast_motion(feats[:PAST], feats[PAST:])
    truth = _qpos(clip)[1:]
    np.testing.assert_allclose(qpos[:, :7], truth[:, :7], atol=1e-6)
    np.testing.assert_allclose(wrap_angle(qpos[:, 7:] - truth[:, 7:]), 0.0, atol=1e-6)


def test_reference_angles_are_wrapped_and_read_back_continuous():
    qpos = _qpos(_clip(frames=PAST + FUTURE))
    qpos[:, 7] = 3.0 + 0.1 * np.arange(len(qpos))  # the unwrapped angle the features would carry
    motion = qpos_motion(qpos)
    assert motion.angles.max() < np.pi and motion.fps == 30.0 and motion.skeleton.num_dofs == 32
    back = simulated_angles(_perfect(motion))
    assert back.shape == (FUTURE, 32)
    np.testing.assert_allclose(wrap_angle(back - qpos[PAST:, 7:]), 0.0, atol=1e-6)
    assert np.abs(np.diff(back[:, 0])).max() < 0.11  # no 2 pi jump where the wrapped reference has one


@pytest.fixture(scope="module")
def kappa() -> Predictor:
    path = shipped_path("mix", "kappa")
    if not path.is_file():
        pytest.skip("no shipped kappa")
    return Predictor.load(path)


@pytest.fixture(scope="module")
def window(kappa) -> np.ndarray:
    """A 90-frame feature window from kappa's own kinematic rollout after a synthetic walk (no data needed)."""
    start = _qpos(_clip(frames=PAST + 1))
    rolled = np.concatenate([start, kinematic_rollout(kappa, start, segments=1, seed=3)])
    return qpos_features(rolled, 30.0)[: PAST + FUTURE]


def test_a_perfect_tracker_scores_exactly_like_the_kinematic_model(kappa, window):
    samples = 3
    angles, resets = tracked_window(kappa, _perfect, window, samples, torch.Generator().manual_seed(5))
    assert angles.shape == (samples, FUTURE, 32) and resets == 0
    forecasts = kappa.forecast(window[None, :PAST], samples, torch.Generator().manual_seed(5))[0]
    np.testing.assert_allclose(wrap_angle(angles - joint_angles(forecasts)), 0.0, atol=1e-4)
    assert np.abs(angles[0] - angles[1]).max() > 1e-2  # distinct latents, distinct forecasts


def test_the_shipped_tracker_rows_track_the_same_forecasts_with_their_switches(kappa, window):
    from anima.track.runs import load_tracker

    cfg, policy, _ = load_tracker("tracker")
    rows = score_tracked(kappa, policy, cfg.env_config(), window[None], samples=2, seed=0)
    assert set(rows) == set(PHYSICS_ROWS) == {"anima", "no_resforce", "no_addact"}
    assert all(r["tracked"] == 2 and r["resets"] >= 0 for r in rows.values())
    kinematic = score_windows(kappa, window[None], samples=2, seed=0)
    for name, row in rows.items():  # physics moves away from the forecast, and each switch changes the motion
        assert row["mae"] != pytest.approx(kinematic["mae"], abs=1e-3), name
    assert rows["no_addact"]["mae"] != pytest.approx(rows["anima"]["mae"], abs=1e-4)
    assert rows["no_resforce"]["mae"] != pytest.approx(rows["anima"]["mae"], abs=1e-4)
