"""The GNN policy: permutation equivariance over sibling joints, consistent log-probs, masking, and the
joint-specialised MLP (every layer per joint, grouped matmuls equal to a per-node loop)."""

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
    obs, *_ = env.step(np.array([ADD_JOINT, 0]))  # root gets a second leaf
    obs, *_ = env.step(np.array([ADD_JOINT, 0, 0]))  # and a third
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
    assert policy.control.log_std.grad is not None and policy.attr_log_std.grad is not None


def _loop_jsmlp(head, h: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
    """The JSMLP node by node: node i through the weights of its own code at every layer."""
    rows = []
    for i in range(h.shape[0]):
        x = h[i]
        for k, layer in enumerate(head.layers):
            x = layer.weight[code[i]] @ x + layer.bias[code[i]]
            if k < len(head.layers) - 1:
                x = torch.tanh(x)
        rows.append(x)
    return torch.stack(rows)


def test_grouped_jsmlp_equals_a_per_node_loop():
    from anima.design.policy import JSMLP
    from anima.rl.gnn import JointGroups

    torch.manual_seed(0)
    head = JSMLP(6, 3, (5, 4), num_index=16)
    for layer in head.layers:  # distinct weights per code (at init all codes share one copy)
        layer.weight.data += 0.3 * torch.randn_like(layer.weight)
        layer.bias.data += 0.3 * torch.randn_like(layer.bias)
    code = torch.tensor([0, 5, 5, 1, 0, 9, 5, 0, 1, 1, 5, 0])
    h = torch.randn(len(code), 6)
    for block in (2, 3, 256):  # groups cut into several blocks, or one block each
        y = head(h, JointGroups(code, block=block))
        torch.testing.assert_close(y, _loop_jsmlp(head, h, code))
    # gradients reach only the rows of the codes present
    head(h, JointGroups(code)).sum().backward()
    grad_rows = head.layers[0].weight.grad.abs().sum((1, 2)) > 0
    assert grad_rows.nonzero().flatten().tolist() == [0, 1, 5, 9]


def test_every_jsmlp_layer_is_joint_specialised():
    """Changing one code's weights in any layer (not only the output layer) changes only that joint."""
    from anima.design.policy import JSMLP
    from anima.rl.gnn import JointGroups

    torch.manual_seed(1)
    head = JSMLP(6, 3, (8, 8), num_index=16)
    code = torch.tensor([0, 1, 2, 5, 6])
    h = torch.randn(5, 6)
    groups = JointGroups(code)
    before = head(h, groups).detach()
    for layer in head.layers:
        with torch.no_grad():
            layer.weight[5] += 0.5
        after = head(h, groups).detach()
        changed = (after - before).abs().sum(1) > 1e-6
        assert changed.tolist() == [False, False, False, True, False]
        before = after


def test_compact_controller_keeps_the_design_joints():
    from anima.design.policy import ExecutionPolicy, _Batch

    torch.manual_seed(2)
    spec = get_spec("locomotion-2d")
    policy = policy_for(spec, gnn=(16, 16), jsmlp=(16,), value_hidden=(8,))
    for p in policy.control.head.parameters():
        p.data += 0.1 * torch.randn_like(p)
    env = DesignEnv("locomotion-2d", fixed_design=_grown_design().to_dict())
    obs, _ = env.reset(seed=0)
    compact = policy.control.compact_state(env.design.codes().tolist(), half=False)
    assert compact["state"]["head.layers.0.weight"].shape[0] == env.design.num_nodes
    restored = ExecutionPolicy.from_compact(compact)
    torch.testing.assert_close(restored.mean(_Batch([obs])), policy.control.mean(_Batch([obs])))


def _grown_design():
    env = DesignEnv("locomotion-2d")
    env.reset(seed=0)
    env.step(np.array([ADD_JOINT, ADD_JOINT]))
    return env.design
