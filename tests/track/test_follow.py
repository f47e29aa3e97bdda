"""follow_motion gives one simulated state per reference frame, in order, across the resets after falls."""

import dataclasses

import numpy as np
import pytest

from anima.metrics.imitation import mpjpe_mm
from anima.paths import MOCAP_ASSETS
from anima.sim.imitation import ImitationEnv
from anima.track.follow import _reference_frame, follow_motion
from anima.track.library import load_library
from anima.track.runs import load_tracker


@pytest.fixture(scope="module")
def tracker_and_walk(tmp_path_factory):
    cfg, policy, _ = load_tracker("tracker")
    library = load_library([str(MOCAP_ASSETS / "02_01.amc")], cache_dir=tmp_path_factory.mktemp("cache"))
    return cfg.env_config(), policy, library.motions[0]


def _reference_qpos(env_cfg, motion) -> np.ndarray:
    env = ImitationEnv(env_cfg, motions=[motion])
    return np.concatenate([_reference_frame(env, t).ref_qpos for t in range(motion.num_frames)])


def test_the_shipped_tracker_follows_the_walk_without_a_reset(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    followed = follow_motion(policy, env_cfg, walk)
    assert followed.resets == [] and followed.num_frames == walk.num_frames == 86
    np.testing.assert_allclose(followed.sim_qpos[0], followed.ref_qpos[0], atol=1e-9)
    # root-relative 29.1 mm as in `anima track eval tracker` (test_shipped.py): it simulates, and it tracks
    assert 5.0 < mpjpe_mm(followed.sim_positions, followed.ref_positions) < 45.0
    assert followed.residual_force_n > 0.0


def test_a_cyclic_motion_is_followed_once_to_its_last_frame(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    once = follow_motion(policy, env_cfg, walk)
    looped = follow_motion(policy, env_cfg, dataclasses.replace(walk, cyclic=True))
    assert looped.num_frames == walk.num_frames and looped.resets == once.resets
    np.testing.assert_array_equal(looped.sim_qpos, once.sim_qpos)


def test_falls_are_reset_onto_the_reference_and_every_frame_stays_in_order(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    followed = follow_motion(policy, env_cfg, walk, residual=False)  # unaided, the shipped tracker falls
    assert len(followed.resets) >= 1 and followed.num_frames == walk.num_frames
    assert followed.residual_force_n == 0.0
    np.testing.assert_allclose(followed.ref_qpos, _reference_qpos(env_cfg, walk), atol=1e-9)
    for frame in followed.resets:  # the reset state is the reference; the frame before it had fallen away
        np.testing.assert_allclose(followed.sim_qpos[frame], followed.ref_qpos[frame], atol=1e-9)
        assert np.abs(followed.sim_qpos[frame - 1] - followed.ref_qpos[frame - 1]).max() > 1e-3


def test_a_stop_rule_is_a_fall_at_the_step_it_fires(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    steps = {"n": 0}

    def every_tenth_step(obs, policy) -> bool:
        steps["n"] += 1
        return steps["n"] % 10 == 0

    followed = follow_motion(policy, env_cfg, walk, stop_when=every_tenth_step)
    assert followed.resets == list(range(10, walk.num_frames - 1, 10))  # 10, 20, ..., 80 of 86 frames
    assert followed.num_frames == walk.num_frames
    for frame in followed.resets:
        np.testing.assert_allclose(followed.sim_qpos[frame], followed.ref_qpos[frame], atol=1e-9)


def test_stop_at_fall_ends_the_result_before_the_first_fall(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    steps = {"n": 0}

    def at_step_25(obs, policy) -> bool:
        steps["n"] += 1
        return steps["n"] == 25

    stopped = follow_motion(policy, env_cfg, walk, stop_when=at_step_25, stop_at_fall=True)
    steps["n"] = 0
    going_on = follow_motion(policy, env_cfg, walk, stop_when=at_step_25)
    assert going_on.resets == [25] and going_on.num_frames == walk.num_frames
    assert stopped.resets == [25] == [stopped.num_frames]  # frames 0..24, all simulated; 25 is the fall's
    np.testing.assert_array_equal(stopped.sim_qpos, going_on.sim_qpos[:25])
    np.testing.assert_array_equal(stopped.ref_qpos, going_on.ref_qpos[:25])
    assert stopped.residual_force_n > 0.0
    steps["n"] = -1000  # it never fires: the whole motion, as without stop_at_fall
    whole = follow_motion(policy, env_cfg, walk, stop_when=at_step_25, stop_at_fall=True)
    assert whole.resets == [] and whole.num_frames == walk.num_frames


def test_zeroed_residual_angles_change_the_motion(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    short = walk.slice(0, 20)
    tracked = follow_motion(policy, env_cfg, short)
    straight_pd = follow_motion(policy, env_cfg, short, angle_residuals=False)
    assert np.abs(tracked.sim_qpos[1:] - straight_pd.sim_qpos[1:]).max() > 1e-3
    np.testing.assert_array_equal(tracked.sim_qpos, follow_motion(policy, env_cfg, short).sim_qpos)


def test_a_chained_motion_goes_on_from_the_given_state(tracker_and_walk):
    env_cfg, policy, walk = tracker_and_walk
    whole = follow_motion(policy, env_cfg, walk)
    first = follow_motion(policy, env_cfg, walk.slice(0, 41))
    # the same run while the 0.5 s of future frames the tracker sees lie inside both clips
    np.testing.assert_allclose(first.sim_qpos[:26], whole.sim_qpos[:26], atol=1e-9)
    state = (first.sim_qpos[-1], first.final_qvel)
    second = follow_motion(policy, env_cfg, walk.slice(40), initial_state=state)
    np.testing.assert_array_equal(second.sim_qpos[0], first.sim_qpos[-1])  # not the reference's frame 40
    assert np.abs(second.sim_qpos[0] - second.ref_qpos[0]).max() > 1e-3
    at_rest = follow_motion(policy, env_cfg, walk.slice(40, 45), initial_state=(state[0], 0.0 * state[1]))
    assert np.abs(at_rest.sim_qpos[1] - second.sim_qpos[1]).max() > 1e-3  # the given velocity is used
