"""GAE against a plain per-env Python loop, with terminations, truncations and bootstrapping."""

from __future__ import annotations

import numpy as np
import pytest

from anima.rl.ppo import compute_gae


def gae_loop(rewards, values, next_values, terminated, truncated, gamma, lam):
    t_len, n = rewards.shape
    adv = np.zeros((t_len, n))
    for e in range(n):
        running = 0.0
        for t in reversed(range(t_len)):
            if terminated[t, e]:
                target = rewards[t, e]
                running = 0.0
            elif truncated[t, e]:
                target = rewards[t, e] + gamma * next_values[t, e]
                running = 0.0
            else:
                target = rewards[t, e] + gamma * next_values[t, e]
            delta = target - values[t, e]
            running = delta + gamma * lam * running
            adv[t, e] = running
    return adv


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gae_matches_loop(seed):
    rng = np.random.default_rng(seed)
    t_len, n = 37, 5
    rewards = rng.normal(size=(t_len, n))
    values = rng.normal(size=(t_len, n))
    next_values = rng.normal(size=(t_len, n))
    terminated = rng.random((t_len, n)) < 0.1
    truncated = (rng.random((t_len, n)) < 0.1) & ~terminated
    assert terminated.any() and truncated.any()
    adv, ret = compute_gae(rewards, values, next_values, terminated, truncated, 0.95, 0.9)
    expected = gae_loop(rewards, values, next_values, terminated, truncated, 0.95, 0.9)
    np.testing.assert_allclose(adv, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, expected + values, rtol=1e-5, atol=1e-5)
    assert adv.dtype == np.float32 and ret.dtype == np.float32


def test_truncation_bootstraps_and_termination_does_not():
    # one env, 2 steps, episode ends at t=0; lam = 1 so the advantage is the n-step return minus value
    r = np.array([[1.0], [2.0]])
    v = np.array([[0.5], [0.25]])
    nv = np.array([[10.0], [3.0]])  # V(final obs of episode 1) = 10, V(s_2) = 3
    no = np.zeros((2, 1), bool)
    ended = np.array([[True], [False]])
    adv_trunc, _ = compute_gae(r, v, nv, no, ended, 0.5, 1.0)
    adv_term, _ = compute_gae(r, v, nv, ended, no, 0.5, 1.0)
    assert adv_trunc[0, 0] == pytest.approx(1.0 + 0.5 * 10.0 - 0.5)  # bootstraps, does not leak step 1
    assert adv_term[0, 0] == pytest.approx(1.0 - 0.5)  # terminal: no bootstrap
    assert adv_trunc[1, 0] == adv_term[1, 0] == pytest.approx(2.0 + 0.5 * 3.0 - 0.25)
