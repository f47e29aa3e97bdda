"""The rollout runner's device path (an env whose arrays are torch tensors, ``array_device``) records
exactly what its numpy path records for the same env: observations, actions, log-probs, rewards, flags,
final observations, episode records, across iterations."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import torch

from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, ppo_update, prepare_batch, train
from anima.rl.rollout import BatchedEnvFn, EnvRunner
from tests.rl.rl_testenvs import Line

NUM_ENVS = 4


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


def test_act_answers_in_the_observations_kind():
    """numpy observations get numpy actions; tensors get tensors on their device (nothing to the host), and
    both draw the same actions from the same noise stream."""
    policy = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,), log_std=0.0)
    obs = np.array([[0.3, -1.0], [2.0, 0.5]], np.float32)
    a_np, lp_np = policy.act(obs, generator=torch.Generator().manual_seed(5))
    a_t, lp_t = policy.act(torch.from_numpy(obs), generator=torch.Generator().manual_seed(5))
    assert isinstance(a_np, np.ndarray) and isinstance(lp_np, np.ndarray)
    assert isinstance(a_t, torch.Tensor) and isinstance(lp_t, torch.Tensor)
    np.testing.assert_array_equal(a_t.numpy(), a_np)
    np.testing.assert_array_equal(lp_t.numpy(), lp_np)
    other, _ = policy.act(obs, generator=torch.Generator().manual_seed(6))
    assert not np.array_equal(other, a_np)  # the noise comes from the generator given


def _trained_parameters(device: torch.device | None, tmp_path, resume_at: int | None = None) -> torch.Tensor:
    cfg = PPOConfig(iterations=3, steps_per_iteration=48, minibatch_size=16, epochs=2, num_workers=1,
                    envs_per_worker=NUM_ENVS, seed=11, hidden=(8,), value_hidden=(8,), checkpoint_every=1,
                    tensorboard=False)
    env_fn = BatchedEnvFn(functools.partial(Line, device=device))
    run = tmp_path / ("device" if device is not None else "numpy")
    if resume_at is not None:  # stop after `resume_at` iterations, then resume to the end in a new trainer
        train(dataclasses.replace(cfg, iterations=resume_at), env_fn, run_dir=run)
        result = train(cfg, env_fn, run_dir=run, resume=True)
    else:
        result = train(cfg, env_fn, run_dir=run)
    return torch.cat([p.detach().reshape(-1) for p in result.policy.parameters()])


def test_ppo_training_on_the_device_path_is_the_numpy_training(tmp_path):
    """The trainer with a device env (policy moved to the env's device, batch kept there, a resume in the
    middle) ends with exactly the parameters of the numpy path."""
    host = _trained_parameters(None, tmp_path)
    device = _trained_parameters(torch.device("cpu"), tmp_path, resume_at=1)
    fresh = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,))
    assert host.shape == torch.cat([p.reshape(-1) for p in fresh.parameters()]).shape
    torch.testing.assert_close(device, host, rtol=0, atol=0)
