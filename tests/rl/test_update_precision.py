"""bfloat16 updates: autocast really engages (log-probs move by rounding, not by more), the old log-probs
are recomputed on the same path so the ratio starts at 1, and a run trains to finite, different weights."""

import numpy as np
import torch

import tests.rl.rl_testenvs as envs
from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, batched_log_prob, train, update_autocast

TINY = {"hidden": (64, 64), "value_hidden": (64, 64), "torch_threads": 1, "tensorboard": False}


def _policy_and_batch(seed: int = 0):
    torch.manual_seed(seed)
    policy = GaussianMLPPolicy(24, 6, hidden=(256, 256), out_gain=1.0)
    obs = torch.randn(512, 24)
    with torch.no_grad():
        actions = policy.mean_action(obs) + 0.1 * torch.randn(512, 6)
    return policy, obs, actions


def test_bfloat16_log_probs_differ_by_rounding_only():
    policy, obs, actions = _policy_and_batch()
    exact = batched_log_prob(policy, obs, actions)
    with update_autocast(PPOConfig(update_precision="bfloat16")):
        rounded = batched_log_prob(policy, obs, actions)
    with update_autocast(PPOConfig(update_precision="float32")):
        same = batched_log_prob(policy, obs, actions)
    assert torch.equal(same, exact)  # float32 is the plain path
    diff = (rounded - exact).abs()
    assert diff.max() > 0  # autocast engaged
    assert diff.mean() < 0.05 * exact.abs().mean()  # ... and it is rounding, not another function


def test_recomputed_log_probs_match_the_update_path():
    policy, obs, actions = _policy_and_batch(1)
    cfg = PPOConfig(update_precision="bfloat16")
    with update_autocast(cfg):
        old = batched_log_prob(policy, obs, actions)
        with torch.no_grad():
            new = policy.evaluate(obs[:128], actions[:128])[0].float()
    assert torch.equal(old[:128], new)  # ratio exp(new - old) is exactly 1 before the first step


def test_a_bfloat16_run_trains_to_finite_weights_unlike_float32():
    cfg = {"iterations": 2, "steps_per_iteration": 128, "num_workers": 1, "epochs": 2, "minibatch_size": 64,
           **TINY}
    a = train(PPOConfig(**cfg), envs.PointMassEnv)
    b = train(PPOConfig(**cfg, update_precision="bfloat16"), envs.PointMassEnv)
    wa, wb = a.policy.state_dict()["actor.0.weight"], b.policy.state_dict()["actor.0.weight"]
    assert torch.isfinite(wb).all() and not torch.equal(wa, wb)
    assert np.isclose(float(wa.abs().mean()), float(wb.abs().mean()), rtol=0.05)
