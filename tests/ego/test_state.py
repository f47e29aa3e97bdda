"""Heading-frame states: invariance to where the wearer walks, and integration back to a path."""

import numpy as np
import pytest

from anima.ego.state import ANGLES, HEIGHT, LINEAR, STATE_DIM, qpos_from_state, state_from_qpos
from anima.motion.rotations import heading_angle, quat_from_axis_angle, quat_mul, quat_rotate


def _turned(qpos: np.ndarray, yaw: float, shift: np.ndarray) -> np.ndarray:
    turn = np.broadcast_to(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(yaw)), (len(qpos), 4))
    out = qpos.copy()
    out[:, :3] = quat_rotate(turn, qpos[:, :3]) + shift
    out[:, 3:7] = quat_mul(turn, qpos[:, 3:7])
    return out


def test_state_does_not_depend_on_world_position_or_heading(walk_qpos):
    state = state_from_qpos(walk_qpos, 30.0)
    moved = state_from_qpos(_turned(walk_qpos, 2.1, np.array([3.0, -7.0, 0.0])), 30.0)
    assert state.shape == (len(walk_qpos), STATE_DIM)
    assert np.allclose(state, moved, atol=1e-4)
    assert np.allclose(state[:, ANGLES], walk_qpos[:, 7:], atol=1e-6)
    assert np.allclose(state[:, HEIGHT][:, 0], walk_qpos[:, 2], atol=1e-6)


def test_walking_forward_is_velocity_along_the_facing_direction(walk_qpos):
    state = state_from_qpos(walk_qpos, 30.0)
    # the walk covers its distance at about its mean speed; the heading is the yaw of the root's +x axis,
    # and a cmu08 body faces along its root's -y: walking forward is negative heading-frame y
    speed = np.linalg.norm(walk_qpos[-1, :2] - walk_qpos[0, :2]) / ((len(walk_qpos) - 1) / 30.0)
    mean_velocity = np.mean(state[:, LINEAR], axis=0)
    assert mean_velocity[1] == pytest.approx(-speed, rel=0.1)
    assert abs(mean_velocity[0]) < 0.1 * speed


def test_integrating_the_states_returns_the_path(walk_qpos):
    state = state_from_qpos(walk_qpos, 30.0)
    back = qpos_from_state(state, 30.0, walk_qpos[0, :2], float(heading_angle(walk_qpos[0, 3:7])))
    assert np.abs(back[:, :2] - walk_qpos[:, :2]).max() < 0.05
    assert np.allclose(back[:, 7:], walk_qpos[:, 7:], atol=1e-5)
    dots = np.abs(np.sum(back[:, 3:7] * walk_qpos[:, 3:7], axis=1))
    assert dots.min() > 0.999
