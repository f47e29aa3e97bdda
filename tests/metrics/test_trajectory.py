"""minADE_K / minFDE_K and the velocity baselines on hand examples."""

from __future__ import annotations

import numpy as np

from anima.metrics.trajectory import constant_velocity, displacement, min_ade, min_fde, zero_velocity


def test_displacement_is_plain_l2():
    np.testing.assert_allclose(displacement(np.array([[3.0, 4.0]]), np.zeros((1, 2))), [5.0])


def test_min_ade_fde_hand_example():
    gt = np.zeros((2, 2, 2))  # 2 agents, T = 2
    pred = np.zeros((2, 2, 2, 2))  # K = 2
    pred[0, 0] = [[3, 4], [0, 0]]  # agent 0, sample 0: errors 5, 0 -> ADE 2.5, FDE 0
    pred[1, 0] = [[1, 0], [0, 2]]  # agent 0, sample 1: errors 1, 2 -> ADE 1.5, FDE 2
    pred[0, 1] = [[0, 0], [6, 8]]  # agent 1, sample 0: errors 0, 10 -> ADE 5, FDE 10
    pred[1, 1] = [[0, 3], [0, 4]]  # agent 1, sample 1: errors 3, 4 -> ADE 3.5, FDE 4
    np.testing.assert_allclose(min_ade(pred, gt), [1.5, 3.5])
    # the best sample is chosen per agent and per metric: agent 0's best FDE is sample 0
    np.testing.assert_allclose(min_fde(pred, gt), [0.0, 4.0])


def test_best_of_k_is_per_agent_not_joint():
    gt = np.zeros((2, 1, 2))
    pred = np.array([[[[1.0, 0]], [[9.0, 0]]], [[[9.0, 0]], [[1.0, 0]]]])  # each sample good for one agent
    np.testing.assert_allclose(min_ade(pred, gt), [1.0, 1.0])  # a joint min would give 5 for both


def test_velocity_baselines():
    obs = np.array([[[0.0, 0.0], [1.0, 0.5]]])
    np.testing.assert_allclose(constant_velocity(obs, 3), [[[2, 1], [3, 1.5], [4, 2]]])
    np.testing.assert_allclose(zero_velocity(obs, 2), [[[1, 0.5], [1, 0.5]]])
