"""Gaussian MLP policy: log-prob/entropy vs torch.distributions, init, parameter groups."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.distributions import Normal

from anima.rl.policies import GaussianMLPPolicy, Policy


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_log_prob_and_entropy_match_torch_distributions(activation):
    torch.manual_seed(0)
    pol = GaussianMLPPolicy(
        5, 3, hidden=(16, 8), value_hidden=(16,), activation=activation, log_std=-1.0, out_gain=1.0
    )
    obs = torch.randn(11, 5)
    act = torch.randn(11, 3)
    logp, ent, value = pol.evaluate(obs, act)
    dist = Normal(pol.mean_action(obs), torch.exp(pol.log_std))
    torch.testing.assert_close(logp, dist.log_prob(act).sum(-1))
    torch.testing.assert_close(ent, dist.entropy().sum(-1))
    assert value.shape == (11,)
    a, lp = pol.act(obs.numpy(), generator=torch.Generator().manual_seed(3))
    assert a.shape == (11, 3) and a.dtype == np.float32
    torch.testing.assert_close(torch.from_numpy(lp), dist.log_prob(torch.from_numpy(a)).sum(-1))


def test_defaults_near_zero_action_fixed_std_and_deterministic_mean():
    torch.manual_seed(0)
    pol = GaussianMLPPolicy(20, 6)
    assert isinstance(pol, Policy)
    assert [m.out_features for m in pol.actor if isinstance(m, torch.nn.Linear)] == [512, 256, 6]
    assert torch.allclose(pol.log_std, torch.full((6,), -2.3))
    assert not any(p is pol.log_std for p in pol.parameters())  # fixed
    obs = np.random.default_rng(0).normal(size=(64, 20)).astype(np.float32)
    mean, _ = pol.act(obs, deterministic=True)
    assert np.abs(mean).max() < 0.05  # zero action = reference pose for residual control
    np.testing.assert_allclose(mean, pol.mean_action(obs).detach().numpy())
    sample, _ = pol.act(obs, generator=torch.Generator().manual_seed(0))
    assert 0.07 < float(np.std(sample - mean)) < 0.13  # std exp(-2.3) ~ 0.1


def test_parameter_groups_are_disjoint_and_complete():
    pol = GaussianMLPPolicy(4, 2, hidden=(8,), value_hidden=(8,), learn_log_std=True)
    pi, v = {id(p) for p in pol.policy_parameters()}, {id(p) for p in pol.value_parameters()}
    assert not pi & v
    assert pi | v == {id(p) for p in pol.parameters()}
    assert id(pol.log_std) in pi


def test_normalizer_travels_in_state_dict():
    a = GaussianMLPPolicy(3, 1, hidden=(8,), value_hidden=(8,))
    a.update_normalizer(np.random.default_rng(0).normal(5.0, 2.0, size=(500, 3)))
    b = GaussianMLPPolicy(3, 1, hidden=(8,), value_hidden=(8,))
    b.load_state_dict(a.state_dict())
    obs = torch.randn(4, 3)
    torch.testing.assert_close(a.value(obs), b.value(obs))
    assert b.normalizer.rms.count == 500
