"""Agent-aware attention masks, equivariance over agents, padding, and incremental == full decoding."""

from __future__ import annotations

import torch

from anima.traj.model import (
    AgentAwareAttention,
    AgentFormer,
    TrajectorySampler,
    agent_pool,
    causal_block_mask,
    flatten_time_major,
    same_agent_mask,
    time_encoding,
    unflatten_time_major,
)
from tests.traj.conftest import TINY


def test_same_agent_mask_hand_example():
    # N = 2 agents, 3 query blocks, 2 key blocks: element i is agent i mod 2
    m = same_agent_mask(6, 4, 2)
    expected = torch.tensor([[1, 0, 1, 0], [0, 1, 0, 1]] * 3, dtype=torch.bool)
    assert torch.equal(m, expected)


def test_causal_block_mask_hand_example():
    m = causal_block_mask(3, 2)
    allowed = torch.tensor(
        [[1, 1, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0], [1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1],
         [1, 1, 1, 1, 1, 1]], dtype=torch.bool)
    assert torch.equal(m == 0, allowed)
    assert torch.all(m[~allowed] == float("-inf"))


def test_flatten_is_time_major():
    x = torch.arange(2 * 3 * 4).float().view(1, 2, 3, 4)  # [B, N=2, T=3, d]
    flat = flatten_time_major(x)
    assert torch.equal(flat[0, 1], x[0, 1, 0]) and torch.equal(flat[0, 2], x[0, 0, 1])
    assert torch.equal(unflatten_time_major(flat, 2), x)
    assert torch.equal(agent_pool(flat, 2), x.mean(dim=2))


def test_time_encoding_formula():
    tau = time_encoding(torch.tensor([0.0, 3.0]), 4)
    expected = torch.tensor([[0.0, 1.0, 0.0, 1.0], [torch.sin(torch.tensor(3.0)), torch.cos(torch.tensor(3.0)),
                             torch.sin(torch.tensor(0.03)), torch.cos(torch.tensor(0.03))]])
    torch.testing.assert_close(tau, expected)


def test_agent_aware_logits_pick_self_or_other_projection():
    torch.manual_seed(0)
    att = AgentAwareAttention(8, 2, 0.0, agent_aware=True)
    q, kv = torch.randn(1, 6, 8), torch.randn(1, 4, 8)  # N = 2
    logits = att.scores(q, att.project_kv(kv), num_agents=2)
    scale = 1 / 2.0  # sqrt(head dim 4)
    qs, ks = att._heads(att.q_self(q)), att._heads(att.k_self(kv))
    qo, ko = att._heads(att.q_other(q)), att._heads(att.k_other(kv))
    same, other = qs @ ks.transpose(-1, -2) * scale, qo @ ko.transpose(-1, -2) * scale
    m = same_agent_mask(6, 4, 2)
    torch.testing.assert_close(logits[..., m], same[..., m])
    torch.testing.assert_close(logits[..., ~m], other[..., ~m])
    # with the self projections equal to the other ones, agent-aware attention is plain attention
    att.q_self.load_state_dict(att.q_other.state_dict())
    att.k_self.load_state_dict(att.k_other.state_dict())
    plain = AgentAwareAttention(8, 2, 0.0, agent_aware=False)
    plain.load_state_dict({k: v for k, v in att.state_dict().items() if "self" not in k})
    torch.testing.assert_close(att(q, kv, 2), plain(q, kv, 2))


def _model(agent_aware=True):
    torch.manual_seed(0)
    from dataclasses import replace

    return AgentFormer(replace(TINY, agent_aware=agent_aware)).eval()


def _forward(model, obs, valid, z):
    origin, ctx, mem_mask = model.encode_past(obs, valid)
    mu, _ = model.prior(ctx, obs.shape[1])
    pred = model.decode(z, obs[:, :, -1], origin, ctx, valid, mem_mask, 12)
    return mu, pred


def test_permutation_equivariance_over_agents():
    torch.manual_seed(1)
    model = _model()
    obs = torch.randn(2, 5, 8, 2).cumsum(dim=2)
    valid = torch.ones(2, 5, dtype=torch.bool)
    z = torch.randn(3, 2, 5, TINY.z_dim)
    perm = torch.tensor([3, 0, 4, 1, 2])
    mu, pred = _forward(model, obs, valid, z)
    mu_p, pred_p = _forward(model, obs[:, perm], valid, z[:, :, perm])
    torch.testing.assert_close(mu_p, mu[:, perm], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(pred_p, pred[:, :, perm], atol=1e-5, rtol=1e-4)
    # the agent-aware model really distinguishes agents: the other-agent branch is not the self branch
    assert not torch.allclose(pred[:, :, 0], pred[:, :, 1])


def test_padding_does_not_change_real_agents():
    torch.manual_seed(2)
    model = _model()
    obs = torch.randn(1, 3, 8, 2).cumsum(dim=2)
    z = torch.randn(2, 1, 3, TINY.z_dim)
    mu, pred = _forward(model, obs, torch.ones(1, 3, dtype=torch.bool), z)
    padded = torch.cat([obs, obs[:, :1].expand(-1, 2, -1, -1) + 50.0], dim=1)
    valid = torch.tensor([[True, True, True, False, False]])
    zp = torch.cat([z, torch.randn(2, 1, 2, TINY.z_dim)], dim=2)
    mu2, pred2 = _forward(model, padded, valid, zp)
    torch.testing.assert_close(mu2[:, :3], mu, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(pred2[:, :, :3], pred, atol=1e-5, rtol=1e-4)


def test_incremental_decoding_equals_full_causal_pass():
    torch.manual_seed(3)
    for aa in (True, False):
        model = _model(aa)
        obs = torch.randn(2, 3, 8, 2).cumsum(dim=2)
        valid = torch.tensor([[True, True, True], [True, True, False]])
        z = torch.randn(1, 2, 3, TINY.z_dim)
        origin, ctx, mem_mask = model.encode_past(obs, valid)
        pred = model.decode(z, obs[:, :, -1], origin, ctx, valid, mem_mask, 12)[0]  # [B, N, T, 2]
        scale = TINY.traj_scale
        cur = (obs[:, :, -1:] - origin) / scale
        feeds = torch.cat([cur, (pred[:, :, :-1] - origin) / scale], dim=2)
        full = model.decode_full(feeds, z[0], origin, ctx, valid, mem_mask)
        torch.testing.assert_close(full[valid], pred[valid], atol=1e-4, rtol=1e-4)


def test_sampler_shapes_and_mean_mode():
    torch.manual_seed(4)
    sampler = TrajectorySampler(TINY, num_samples=5)
    pooled = torch.randn(2, 3, TINY.d_model)
    z, a, b = sampler(pooled, None)
    assert z.shape == a.shape == b.shape == (5, 2, 3, TINY.z_dim)
    assert torch.equal(z, b)
    eps = torch.randn(2, TINY.z_dim)
    z2, _, _ = sampler(pooled, eps)
    torch.testing.assert_close(z2, a * eps[None, :, None] + b)
