"""Heading-frame helpers and every reward term on hand examples."""

import numpy as np
import pytest

from anima.sim import frames
from anima.sim.rewards import (
    RewardConfig,
    WeightedMean,
    combine,
    end_effector_reward,
    pose_reward,
    residual_reward,
    residual_scale,
    root_pose_reward,
    root_position_reward,
    root_velocity_reward,
    term_weights,
    velocity_reward,
)


def _about(axis, angle):
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(axis, float)])


def test_yaw_and_dehead():
    yaw_only = _about([0, 0, 1], 0.7)
    assert frames.yaw(yaw_only) == pytest.approx(0.7)
    assert np.allclose(frames.dehead(yaw_only), [1, 0, 0, 0], atol=1e-12)
    tilt = _about([1, 0, 0], 0.3)
    assert frames.yaw(tilt) == pytest.approx(0.0)
    both = frames.mul(yaw_only, tilt)  # yaw applied after the tilt
    assert np.allclose(frames.dehead(both), tilt, atol=1e-12)


@pytest.mark.parametrize("flip_axis", [[0, 1, 0], [1, 0, 0], [0.6, 0.8, 0]])
def test_heading_stays_put_through_a_flip(flip_axis):
    """A backflip, side flip or cartwheel rotates about a horizontal axis: the heading must not move, even
    when the body's forward axis points straight up or backwards (where the yaw of one axis jumps by pi)."""
    facing = _about([0, 0, 1], 0.7)
    for angle in np.linspace(0.0, 2 * np.pi, 37):
        if abs(angle - np.pi) < 1e-3:
            continue  # exactly inverted: the one singular orientation
        q = frames.mul(facing, _about(flip_axis, angle))
        assert frames.yaw(q) == pytest.approx(0.7, abs=1e-9)
        assert frames.yaw(-q) == pytest.approx(0.7, abs=1e-9)  # the same rotation


def test_rotate_matches_the_rotation_matrix():
    q = frames.mul(_about([0, 0, 1], 0.4), _about([0.6, 0.8, 0], 1.1))
    v = np.array([[0.3, -1.2, 2.0], [1.0, 0.0, 0.0]])
    w, x, y, z = q
    matrix = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                       [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                       [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(frames.rotate(q, v), v @ matrix.T)


def test_to_heading_rotates_world_into_the_facing_frame():
    # facing +Y (yaw 90 deg): a world velocity along +Y is "forward" (+X) in the heading frame
    assert np.allclose(frames.to_heading(np.array([0.0, 2.0, 1.0]), np.pi / 2), [2.0, 0.0, 1.0])
    batch = frames.to_heading(np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 0.0]]), np.array([np.pi / 2, 0.0]))
    assert np.allclose(batch, [[2.0, 0.0, 0.0], [1.0, 0.0, 0.0]])


def test_angle_between_and_local_quats():
    a, b = _about([0, 1, 0], 0.2), _about([0, 1, 0], 0.5)
    assert frames.angle_between(a, b) == pytest.approx(0.3)
    assert frames.angle_between(a, -a) == pytest.approx(0.0, abs=1e-6)  # q and -q are one rotation
    world = np.stack([a, frames.mul(a, b)])
    assert np.allclose(frames.local_quats(world, np.array([-1, 0])), b[None])


def test_reward_terms_on_hand_examples():
    cfg = RewardConfig()
    # pose: two bodies off by 0.5 rad and 0.1 rad, the first a foot (weight 0.2)
    r = pose_reward(np.array([0.5, 0.1]), np.array([0.2, 1.0]), cfg.k_pose)
    assert r == pytest.approx(np.exp(-2.0 * (0.1**2 + 0.1**2)))
    assert velocity_reward(np.array([1.0, 2.0]), 0.005) == pytest.approx(np.exp(-0.005 * 5))
    ee = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.2]])
    assert end_effector_reward(ee, 20.0) == pytest.approx(np.exp(-20 * 0.05))
    assert root_pose_reward(0.1, 0.05, 300, 300) == pytest.approx(np.exp(-300 * 0.01 - 300 * 0.0025))
    assert root_velocity_reward(np.array([1.0, 0, 0]), np.array([0, 0, 2.0]), 1.0, 0.1) == pytest.approx(
        np.exp(-1.0 - 0.4))
    assert residual_reward(np.array([0.5, 0.5]), 1.0) == pytest.approx(np.exp(-0.5))
    assert root_position_reward(np.array([0.3, -0.4, 0.0]), 10.0) == pytest.approx(np.exp(-10 * 0.25))
    # batched: leading dims are kept
    assert pose_reward(np.zeros((4, 3)), np.ones(3), 2.0).shape == (4,)


def test_combine_normalizes_by_the_weights_in_use():
    weights = term_weights(RewardConfig(), "none")
    assert "residual" not in weights
    terms = {"pose": 1.0, "vel": 0.0, "ee": 0.5, "root_pose": 1.0, "root_vel": 0.0}
    # w_vel = 0 is ignored; (0.5*1 + 0.3*0.5 + 0.05*1 + 0.1*0) / 0.95
    assert combine(terms, weights) == pytest.approx((0.5 + 0.15 + 0.05) / 0.95)
    implicit = term_weights(RewardConfig(), "implicit")
    assert combine({**terms, "residual": 1.0}, implicit) == pytest.approx((0.5 + 0.15 + 0.05 + 0.05) / 1.0)
    explicit = term_weights(RewardConfig(), "explicit")
    assert explicit["residual"] == 0.1 and explicit["contact_point"] == 0.1 and implicit["residual"] == 0.05
    assert residual_scale(RewardConfig(), "explicit") == 20.0 and residual_scale(RewardConfig(), "implicit") == 1.0


def test_partial_sums_are_the_weighted_sums_of_the_leading_terms():
    mean = WeightedMean(["a", "b", "c"], {"a": 0.5, "b": 0.0, "c": 0.25})  # b has no weight: left out
    terms = {"a": np.array([1.0, 2.0]), "b": np.array([9.0, 9.0]), "c": np.array([4.0, 0.0])}
    assert mean.partial_sums(terms).tolist() == [[0.5, 1.0], [1.5, 1.0]]
    assert mean(terms).tolist() == [2.0, 4 / 3]  # the last row over the weights in use, 0.75
