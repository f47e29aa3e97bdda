"""The humanoid in the loop: PoseReg's states -> a cmu08 reference -> the shipped tracker, value fail-safe."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from anima.ego.config import TrackedConfig
from anima.ego.dataset import EgoSequence
from anima.ego.state import ANGLES, TILT, smooth_states, state_from_qpos
from anima.ego.tracked import (
    Tracker,
    ValueWatch,
    calibrate,
    estimate_motion,
    evaluate_tracked,
    follow_estimate,
    load_threshold,
    save_calibration,
    weights_fingerprint,
)
from anima.errors import CheckpointError, MalformedFileError
from anima.motion.rotations import heading_angle

FRAMES = 40


class _OracleEstimator:
    """Stands in for PoseReg: returns the true states of the walk whatever the flow (the tracker is under test)."""

    def __init__(self, states: np.ndarray):
        self.truth = states
        self.net = torch.nn.Linear(2, 2)

    def states(self, flow: np.ndarray) -> np.ndarray:
        return self.truth[: len(flow)]


@pytest.fixture(scope="module")
def tracker() -> Tracker:
    return Tracker.load(TrackedConfig(smooth=0.0))  # the estimate exactly as given (the oracle is exact)


@pytest.fixture(scope="module")
def walk_states(walk_qpos) -> np.ndarray:
    return state_from_qpos(walk_qpos[:FRAMES], 30.0)


def _sequence(qpos: np.ndarray) -> EgoSequence:
    return EgoSequence("02_00", {"qpos": qpos.astype(np.float32), "fps": np.float32(30.0),
                                 "flow": np.zeros((len(qpos), 4, 4, 2), np.float16)})


def test_the_estimate_keeps_angles_and_height_and_integrates_the_path_from_the_origin(walk_qpos, walk_states):
    motion = estimate_motion(walk_states, 30.0, "walk")
    gt = walk_qpos[:FRAMES]
    np.testing.assert_allclose(motion.angles, gt[:, 7:], atol=1e-6)
    np.testing.assert_allclose(motion.root_pos[:, 2], gt[:, 2], atol=1e-6)
    np.testing.assert_allclose(motion.root_pos[0], [0.0, 0.0, gt[0, 2]], atol=1e-6)
    assert abs(heading_angle(motion.root_quat[:1])[0]) < 1e-6
    walked, gt_walked = (np.linalg.norm(q[-1, :2] - q[0, :2]) for q in (motion.root_pos, gt[:, :3]))
    assert gt_walked > 0.5 and abs(walked - gt_walked) < 0.01 * gt_walked  # same distance, another start


def test_smoothing_keeps_a_constant_damps_jitter_and_keeps_the_tilt_a_unit_quaternion(walk_states):
    assert smooth_states(walk_states, 0.0) is walk_states
    rng = np.random.default_rng(0)
    noisy = walk_states + 0.05 * rng.standard_normal(walk_states.shape).astype(np.float32)
    smoothed = smooth_states(noisy, 2.0)
    np.testing.assert_allclose(np.linalg.norm(smoothed[:, TILT], axis=1), 1.0, atol=1e-5)
    jitter = [np.abs(np.diff(x[:, ANGLES], 2, axis=0)).mean() for x in (noisy, smoothed)]
    assert jitter[1] < 0.2 * jitter[0]
    constant = np.tile(walk_states[:1], (20, 1))
    np.testing.assert_allclose(smooth_states(constant, 3.0), constant, atol=1e-5)


def test_value_watch_records_every_value_and_fires_below_the_threshold():
    class Critic:
        def get_value(self, obs):
            return torch.tensor([float(obs[0, 0])])

    watch = ValueWatch(threshold=1.0)
    fired = [watch(np.array([v]), Critic()) for v in (3.0, 0.5, 2.0, 0.75)]
    assert fired == [False, True, False, True] and watch.fired == 2 and watch.values == [3.0, 0.5, 2.0, 0.75]
    assert not any(ValueWatch()(np.array([v]), Critic()) for v in (-5.0, 0.0))


def test_the_fail_safe_resets_where_the_value_is_low_and_nowhere_without_it(tracker, walk_states):
    free, watch = follow_estimate(tracker, walk_states, 30.0, "walk")
    checked = FRAMES - 2  # every step but the last, which ends the clip before the rule is asked
    assert free.resets == [] and watch.fired == 0 and len(watch.values) == checked
    assert np.abs(free.sim_qpos[1:, 7:] - free.ref_qpos[1:, 7:]).max() > 1e-3  # simulated, not copied
    median = float(np.median(watch.values))
    always, watch = follow_estimate(tracker, walk_states, 30.0, "walk", threshold=np.inf)
    assert always.resets == list(range(1, FRAMES - 1)) and watch.fired == checked
    # reset onto the estimate at each frame; the last is simulated (one step from the reset before it)
    np.testing.assert_allclose(always.sim_qpos[:-1], always.ref_qpos[:-1], atol=1e-9)
    between, watch = follow_estimate(tracker, walk_states, 30.0, "walk", threshold=median)
    assert 0 < watch.fired == len(between.resets) < checked  # some steps score below their median


def test_calibration_is_the_median_value_and_is_refused_for_another_tracker(tracker, walk_qpos, walk_states,
                                                                             tmp_path: Path):
    est = _OracleEstimator(walk_states)
    record = calibrate(est, tracker, [_sequence(walk_qpos[:FRAMES])])
    values = follow_estimate(tracker, walk_states, 30.0, "walk")[1].values
    assert record["typical_value"] == pytest.approx(float(np.median(values)))
    assert record["threshold"] == pytest.approx(0.6 * record["typical_value"]) and record["steps"] == FRAMES - 2
    path = tmp_path / "failsafe.json"
    save_calibration(path, record)
    assert load_threshold(path, est, tracker) == pytest.approx(record["threshold"])
    other = _OracleEstimator(walk_states)  # another PoseReg (fresh random weights)
    with pytest.raises(CheckpointError, match="recalibrate"):
        load_threshold(path, other, tracker)
    smoothed = dataclasses.replace(tracker, cfg=TrackedConfig(smooth=2.0))  # another reference, other values
    with pytest.raises(CheckpointError, match="smooth"):
        load_threshold(path, est, smoothed)
    path.write_text(json.dumps({**record, "format": "something/1"}))
    with pytest.raises(MalformedFileError, match=r"failsafe\.json"):
        load_threshold(path, est, tracker)
    with pytest.raises(FileNotFoundError, match="anima ego failsafe"):
        load_threshold(tmp_path / "missing.json", est, tracker)


def test_fingerprint_follows_the_weights():
    a, b = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    b.load_state_dict(a.state_dict())
    assert weights_fingerprint(a) == weights_fingerprint(b)
    with torch.no_grad():
        b.weight[0, 0] += 1e-3
    assert weights_fingerprint(a) != weights_fingerprint(b)


def test_evaluation_scores_the_simulated_angles_and_splits_the_resets(tracker, walk_qpos, walk_states):
    est = _OracleEstimator(walk_states)
    seq = _sequence(walk_qpos[:FRAMES])
    free = evaluate_tracked(est, tracker, [seq], threshold=None)
    row = free["per_sequence"]["02_00"]
    assert row["n_reset"] == row["n_fall"] == row["n_failsafe"] == 0.0 and row["residual_force_n"] > 0.0
    assert 0.0 < row["e_pose"] < 0.5  # the tracker follows the true walk closely, but not exactly
    always = evaluate_tracked(est, tracker, [seq], threshold=np.inf)["per_sequence"]["02_00"]
    assert always["n_failsafe"] == always["n_reset"] == FRAMES - 2 and always["n_fall"] == 0.0
    assert always["e_pose"] < 0.1 * row["e_pose"]  # reset onto the (true) estimate at every frame but the last


def test_the_shipped_calibration_fits_the_shipped_tracker_and_posereg():
    """Fails when the tracker or PoseReg is replaced without `anima ego failsafe` being rerun."""
    from anima.ego.config import SHIPPED_FAILSAFE
    from anima.ego.posereg import load_model

    record = json.loads(SHIPPED_FAILSAFE.read_text())
    threshold = load_threshold(SHIPPED_FAILSAFE, load_model(None), Tracker.load())
    assert threshold == pytest.approx(0.6 * record["typical_value"]) and record["takes"] > 0
