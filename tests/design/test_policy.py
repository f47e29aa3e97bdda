"""The GNN policy: permutation equivariance over sibling joints, consistent log-probs, masking."""

from __future__ import annotations

import numpy as np
import torch

from anima.design.envs import DesignEnv, get_spec
from anima.design.graph import ADD_JOINT, DEL_JOINT
from anima.design.policy import policy_for
from anima.rl.gnn import GNN, batch_trees


def _swap_siblings(obs: dict, a: int, b: int) -> tuple[dict, np.ndarray]:
    """The same tree with sibling leaves ``a`` and ``b`` stored in each other's place."""
    n = len(obs["parent"])
    perm = np.arange(n)
    perm[a], perm[b] = b, a  # new position i holds old node perm[i]
    inv = np.argsort(perm)
    out = {k: (v[perm] if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v) for k, v in obs.items()}
    out["parent"] = np.array([-1 if p < 0 else inv[p] for p in obs["parent"][perm]], np.int64)
    return out, perm


def _grown_obs(name: str = "locomotion-2d") -> dict:
    env = DesignEnv(name)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.array([ADD_JOINT, 0, 0]))  # root gets a third leaf
    return obs


def test_graphconv_stack_is_permutation_equivariant():
    torch.manual_seed(0)
    gnn = GNN(6, (16, 16, 16))
    parent = np.array([-1, 0, 0, 0, 1, 1, 3], np.int64)
    x = torch.randn(7, 6)
    edges, _, _ = batch_trees([parent])
    perm = np.array([0, 3, 2, 1, 6, 5, 4])  # reorder siblings and their subtrees
    inv = np.argsort(perm)
    p2 = np.array([-1 if p < 0 else inv[p] for p in parent[perm]], np.int64)
    edges2, _, _ = batch_trees([p2])
    torch.testing.assert_close(gnn(x, edges)[torch.from_numpy(perm)], gnn(x[torch.from_numpy(perm)], edges2))


def test_policy_outputs_follow_swapped_siblings():
    spec = get_spec("locomotion-2d")
    torch.manual_seed(0)
    policy = policy_for(spec)
    obs = _grown_obs()
    assert len(obs["parent"]) == 4
    swapped, perm = _swap_siblings(obs, 1, 3)
    for stage in (0, 1):
        o1, o2 = dict(obs, stage=stage), dict(swapped, stage=stage)
        b1 = policy._skeleton_logits if stage == 0 else policy._attr_mean
        from anima.design.policy import _Batch

        y1, y2 = b1(_Batch([o1])), b1(_Batch([o2]))
        torch.testing.assert_close(y1[torch.from_numpy(perm)], y2)
    # with message passing off and the joint index shared, equal-feature siblings get equal outputs
    plain = policy_for(spec, use_gnn=False)
    o = dict(obs, stage=1, code=np.zeros(4, np.int64))
    o["x"] = o["x"].copy()
    o["x"][3] = o["x"][1]
    from anima.design.policy import _Batch

    y = plain._attr_mean(_Batch([o]))
    torch.testing.assert_close(y[1], y[3])
    # the value of a design does not depend on how its siblings are stored
    torch.testing.assert_close(policy.value([obs]), policy.value([swapped]))


def test_act_and_evaluate_agree_and_mask_invalid_edits():
    torch.manual_seed(0)
    envs = [DesignEnv(n) for n in ("locomotion-2d", "locomotion-2d", "gap-crosser")]
    policy = policy_for(envs[0].spec)
    g = torch.Generator().manual_seed(0)
    obs = [e.reset(seed=i)[0] for i, e in enumerate(envs)]
    stored_obs, stored_act, stored_lp = [], [], []
    for _ in range(12):
        actions, lp = policy.act(obs, generator=g)
        for o, a in zip(obs, actions, strict=True):
            if o["stage"] == 0:
                assert (o["mask"][np.arange(len(a)), a]).all()  # never an invalid edit
                assert not (a[0] == DEL_JOINT)
        stored_obs += obs
        stored_act += actions
        stored_lp.append(lp)
        obs = [e.step(a)[0] for e, a in zip(envs, actions, strict=True)]
    assert {o["stage"] for o in stored_obs} == {0, 1, 2}
    logp, ent, value = policy.evaluate(stored_obs, stored_act)
    np.testing.assert_allclose(logp.detach().numpy(), np.concatenate(stored_lp), rtol=1e-4, atol=1e-4)
    assert torch.isfinite(ent).all() and value.shape == (len(stored_obs),)
    (logp.sum() + value.sum()).backward()
    assert policy.ctrl_log_std.grad is not None and policy.attr_log_std.grad is not None
