"""Hand-computed cases for the egocentric metrics (digest-generation §7.4)."""

import numpy as np
import pytest

from anima.metrics.ego import a_accl, e_pose, e_pose_horizon, e_vel, mean_over_sequences, velocities


def test_e_pose_is_the_mean_l2_norm_per_frame_not_per_joint():
    pred = np.array([[3.0, 4.0], [0.0, 0.0]])
    assert e_pose(pred, np.zeros((2, 2))) == pytest.approx(2.5)  # (5 + 0) / 2


def test_e_vel_uses_forward_differences_scaled_by_fps():
    pred = np.array([[0.0], [1.0], [3.0]])
    assert e_vel(pred, np.zeros((3, 1)), fps=1.0) == pytest.approx(1.5)
    assert e_vel(pred, np.zeros((3, 1)), fps=30.0) == pytest.approx(45.0)
    assert e_vel(pred + 7.0, pred, fps=30.0) == pytest.approx(0.0)  # a constant offset has no velocity error


def test_a_accl_is_l1_norm_over_dofs_divided_by_dof_count():
    pred = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, -1.0]])  # v = (1, 0), (2, -1); a = (1, -1)
    assert a_accl(pred, fps=1.0) == pytest.approx(1.0)
    assert a_accl(pred, fps=30.0) == pytest.approx(900.0)
    ramp = np.outer(np.arange(10.0), [0.5, -2.0])
    assert a_accl(ramp) == pytest.approx(0.0)  # constant velocity is perfectly smooth


def test_horizon_only_counts_the_first_seconds():
    gt = np.zeros((90, 3))
    pred = gt.copy()
    pred[30:] = [0.0, 0.0, 2.0]  # wrong only after the first second
    assert e_pose_horizon(pred, gt, seconds=1.0, fps=30.0) == pytest.approx(0.0)
    assert e_pose_horizon(pred, gt, seconds=3.0, fps=30.0) == pytest.approx(2.0 * 60 / 90)
    with pytest.raises(ValueError, match="at least 120"):
        e_pose_horizon(pred, gt, seconds=4.0, fps=30.0)


def test_bad_shapes_and_values_are_refused():
    with pytest.raises(ValueError, match="same"):
        e_pose(np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        e_pose(np.full((2, 2), np.nan), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="at least 3"):
        a_accl(np.zeros((2, 4)))


def test_velocities_and_sequence_mean():
    assert velocities(np.array([[0.0], [2.0]]), fps=10.0).tolist() == [[20.0]]
    assert mean_over_sequences([{"e": 1.0}, {"e": 3.0}]) == {"e": 2.0}  # unweighted, whatever the lengths
