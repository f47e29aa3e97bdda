"""The rollout runner's device path (an env whose arrays are torch tensors, ``array_device``) records
exactly what its numpy path records for the same env: observations, actions, log-probs, rewards, flags,
final observations, episode records, across iterations."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
import torch

from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, ppo_update, prepare_batch
from anima.rl.rollout import BatchedEnvFn, EnvRunner
from anima.sim.frames import namespace

NUM_ENVS = 4


class Line:
    """Points on a line, batched, in numpy or on torch tensors: x += 0.5 a; reward -x^2 (NaN past 1.15,
    for the NaN guard); terminated past |x| > 1, truncated after 5 steps; every reset starts at x = 0."""

    episode_info_keys = ("position",)

    def __init__(self, num_envs: int, device: torch.device | None = None):
        self.num_envs, self.array_device = num_envs, device
        self.xp = namespace(torch.zeros(0)) if device is not None else np
        self.x = self.xp.zeros(num_envs, dtype=self.xp.float32, device=device)
        self.t = self.xp.zeros(num_envs, dtype=self.xp.float32, device=device)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def observe(self):
        return self.xp.stack([self.x, self.t / 5], axis=1)

    def reset_one(self, i: int, seed: int | None):
        self.x[i] = self.t[i] = 0.0
        return self.observe()[i]

    def reset_done(self, done, seed: int | None = None):
        self.x, self.t = self.xp.where(done, 0.0, self.x), self.xp.where(done, 0.0, self.t)
        return self.observe()

    def step_batch(self, actions):
        xp = self.xp
        self.x, self.t = self.x + 0.5 * actions[:, 0], self.t + 1
        reward = xp.where(xp.abs(self.x) > 1.15, float("nan"), -self.x * self.x)
        terminated = xp.abs(self.x) > 1
        info = {"reward/distance": xp.abs(self.x), "position": self.x, "sim_unstable": xp.zeros_like(self.x)}
        return self.observe(), reward, terminated, ~terminated & (self.t >= 5), info


def as_numpy(x):
    return x.numpy() if isinstance(x, torch.Tensor) else x


@pytest.mark.parametrize("reset_every_iteration", [True, False])
def test_device_rollouts_equal_numpy_rollouts(reset_every_iteration):
    policy = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,), log_std=0.5)  # wide: some x pass 1.15
    runners = [EnvRunner(BatchedEnvFn(functools.partial(Line, device=device)), NUM_ENVS, seed=3,
                         reset_every_iteration=reset_every_iteration) for device in (None, torch.device("cpu"))]
    episodes = []
    for iteration in range(2):
        host, device = (runner.collect(policy, iteration, 12) for runner in runners)
        assert isinstance(device.obs, torch.Tensor)
        for field in ("obs", "actions", "log_probs", "rewards", "terminated", "truncated", "last_obs", "final_obs",
                      "final_index"):
            np.testing.assert_array_equal(as_numpy(getattr(device, field)), as_numpy(getattr(host, field)), field)
        assert device.episodes == host.episodes
        episodes += host.episodes
    assert any(e["nan_guard"] for e in episodes) and not all(e["nan_guard"] for e in episodes)
    assert host.final_index.shape[0] > 0  # truncated episodes: final observations were compared


def test_ppo_update_reads_the_device_rollout():
    policy = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,))
    runner = EnvRunner(BatchedEnvFn(functools.partial(Line, device=torch.device("cpu"))), NUM_ENVS, seed=0)
    ro = runner.collect(policy, 0, 8)
    cfg = PPOConfig(steps_per_iteration=32, minibatch_size=16, epochs=1)
    batch, _ = prepare_batch(policy, ro, cfg)
    assert torch.equal(batch.obs, ro.obs.reshape(-1, 2)) and batch.advantages.device == ro.obs.device
    before = [p.clone() for p in policy.parameters()]
    stats = ppo_update(policy, torch.optim.Adam(policy.parameters(), 1e-2), batch, cfg, torch.Generator())
    assert np.isfinite(stats["losses/policy_loss"])
    assert any(not torch.equal(a, b) for a, b in zip(before, policy.parameters(), strict=True))
