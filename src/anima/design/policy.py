"""The Transform2Act policy: three stage-specific GNN sub-policies and a design-conditioned GNN value.

Thesis ch. 3 (digest §3): ``pi = pi^s`` (skeleton edits) / ``pi^z`` (attribute changes) / ``pi^e`` (motor
control) by stage; the three share no parameters. Each is a :class:`~anima.rl.gnn.GNN` (input layer, then
GraphConv [64, 64, 64], sum aggregation, ReLU) followed by a joint-specialised MLP (:class:`JSMLP`: shared
tanh layers [128, 128], then an output layer with its own weights per joint path code, scaled by 0.1 at
init, bias 0):

- skeleton: per-node logits over {NoChange, AddJoint, DelJoint}, invalid edits masked out; the sample's
  log-probability is the sum over its nodes;
- attribute: per-node Gaussian mean of the change ``[A]``, learnable log-std shared by all nodes (init -2.3);
- execution: per-node Gaussian mean of the motor controls of the node's hinges (root row ignored), learnable
  log-std (init 0); its input adds the normalised simulation features to the design features;
- value: a GNN over [design features, simulation features (0 outside execution), one-hot stage], read out at
  the root (plus a mean over nodes when message passing is off), then a tanh MLP [512, 256] -> 1.

``use_gnn=False`` is the "Ours w/o GNNs" ablation: every GraphConv becomes a per-node linear layer.

Simulation features are normalised by two running z-filters (root rows, joint rows) over execution samples.
Observations/actions: see :mod:`anima.design.envs`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from anima.rl.gnn import GNN, IndexLinear, batch_trees, segment_sum
from anima.rl.normalize import ObsNormalizer
from anima.rl.policies import LOG_2PI, mlp

SKELETON, ATTRIBUTE, EXECUTION = 0, 1, 2
NEG = -1e9


class JSMLP(nn.Module):
    """Shared tanh layers, then an :class:`IndexLinear` output keyed on the joint path code."""

    def __init__(self, in_dim: int, out_dim: int, hidden: Sequence[int], num_index: int):
        super().__init__()
        layers: list[nn.Module] = []
        d = in_dim
        for h in hidden:
            layers += [nn.Linear(d, h), nn.Tanh()]
            d = h
        self.body = nn.Sequential(*layers)
        self.out = IndexLinear(d, out_dim, num_index, scale=0.1)

    def forward(self, h: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        return self.out(self.body(h), code)


class _Batch:
    """A list of observations of one stage as a disjoint graph (see ``anima.rl.gnn.batch_trees``)."""

    def __init__(self, obs: list[dict[str, Any]]):
        self.size = len(obs)
        self.x = torch.from_numpy(np.concatenate([o["x"] for o in obs]))
        self.edges, self.graph, self.offsets = batch_trees([o["parent"] for o in obs])
        self.code = torch.from_numpy(np.concatenate([o["code"] for o in obs]))
        parent = np.concatenate([o["parent"] for o in obs])
        self.nonroot = torch.from_numpy(parent >= 0)
        self.sizes = torch.tensor([len(o["parent"]) for o in obs], dtype=torch.float32)
        self.stage = torch.tensor([int(o["stage"]) for o in obs], dtype=torch.int64)
        self.obs = obs

    def mask(self) -> torch.Tensor:
        return torch.from_numpy(np.concatenate([o["mask"] for o in self.obs]))

    def sim(self) -> torch.Tensor:
        return torch.from_numpy(np.concatenate([o["sim"] for o in self.obs]))


def _gauss_logp(mean: torch.Tensor, log_std: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    z = (a - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * LOG_2PI).sum(-1)


class Transform2ActPolicy(nn.Module):
    """Structured actor-critic over design graphs (``structured = True``, see ``anima.rl``)."""

    structured = True

    def __init__(
        self,
        design_dim: int,
        sim_dim: int,
        attr_dim: int,
        ctrl_dim: int,
        num_codes: int,
        root_features: int = 11,
        gnn: Sequence[int] = (64, 64, 64),
        jsmlp: Sequence[int] = (128, 128),
        value_hidden: Sequence[int] = (512, 256),
        use_gnn: bool = True,
        control_log_std: float = 0.0,
        attr_log_std: float = -2.3,
        obs_clip: float = 5.0,
    ):
        super().__init__()
        self.kwargs = {k: (list(v) if isinstance(v, tuple) else v) for k, v in locals().items()
                       if k not in ("self", "__class__")}
        self.attr_dim, self.ctrl_dim, self.root_features = attr_dim, ctrl_dim, root_features
        self.use_gnn = use_gnn
        self.skel_gnn = GNN(design_dim, gnn, use_gnn)
        self.skel_head = JSMLP(gnn[-1], 3, jsmlp, num_codes)
        self.attr_gnn = GNN(design_dim, gnn, use_gnn)
        self.attr_head = JSMLP(gnn[-1], attr_dim, jsmlp, num_codes)
        self.ctrl_gnn = GNN(design_dim + sim_dim, gnn, use_gnn)
        self.ctrl_head = JSMLP(gnn[-1], ctrl_dim, jsmlp, num_codes)
        self.value_gnn = GNN(design_dim + sim_dim + 3, gnn, use_gnn)
        readout = gnn[-1] * (1 if use_gnn else 2)
        self.value_mlp = mlp([readout, *value_hidden, 1], "tanh", out_gain=1.0)
        self.attr_log_std = nn.Parameter(torch.full((attr_dim,), float(attr_log_std)))
        self.ctrl_log_std = nn.Parameter(torch.full((ctrl_dim,), float(control_log_std)))
        self.root_norm = ObsNormalizer(root_features, clip=obs_clip)
        self.joint_norm = ObsNormalizer(sim_dim - root_features, clip=obs_clip)

    # -- features --------------------------------------------------------------------------------------
    def _sim_features(self, b: _Batch) -> torch.Tensor:
        """Normalised simulation features ``[N, S]``; zero for nodes of non-execution samples."""
        sim = b.sim()
        r = self.root_features
        out = torch.zeros_like(sim)
        root = ~b.nonroot
        out[root, :r] = self.root_norm(sim[root, :r])
        out[b.nonroot, r:] = self.joint_norm(sim[b.nonroot, r:])
        execution = (b.stage == EXECUTION)[b.graph]
        return out * execution.unsqueeze(-1).to(out.dtype)

    def _skeleton_logits(self, b: _Batch) -> torch.Tensor:
        logits = self.skel_head(self.skel_gnn(b.x, b.edges), b.code)
        return torch.where(b.mask(), logits, torch.full_like(logits, NEG))

    def _attr_mean(self, b: _Batch) -> torch.Tensor:
        return self.attr_head(self.attr_gnn(b.x, b.edges), b.code)

    def _ctrl_mean(self, b: _Batch) -> torch.Tensor:
        h = self.ctrl_gnn(torch.cat([b.x, self._sim_features(b)], -1), b.edges)
        return self.ctrl_head(h, b.code)[b.nonroot]

    def _value(self, b: _Batch) -> torch.Tensor:
        stage = nn.functional.one_hot(b.stage, 3).to(b.x.dtype)[b.graph]
        h = self.value_gnn(torch.cat([b.x, self._sim_features(b), stage], -1), b.edges)
        feat = h[b.offsets]
        if not self.use_gnn:
            feat = torch.cat([feat, segment_sum_rows(h, b.graph, b.size) / b.sizes.unsqueeze(-1)], -1)
        return self.value_mlp(feat).squeeze(-1)

    # -- per-stage distributions -------------------------------------------------------------------------
    def _stage_logp(self, b: _Batch, stage: int, actions: list[np.ndarray] | None,
                    generator: torch.Generator | None, deterministic: bool
                    ) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray] | None]:
        """``(log_prob[B], entropy[B], sampled actions or None)`` for a batch of one stage."""
        if stage == SKELETON:
            logits = self._skeleton_logits(b)
            logp_all = torch.log_softmax(logits, -1)
            if actions is None:
                if deterministic:
                    a = logits.argmax(-1)
                else:
                    u = torch.rand(logits.shape, generator=generator).clamp_(1e-10, 1 - 1e-7)
                    a = (logits - torch.log(-torch.log(u))).argmax(-1)
            else:
                a = torch.from_numpy(np.concatenate(actions)).long()
            lp = logp_all.gather(-1, a.unsqueeze(-1)).squeeze(-1)
            ent = -(logp_all.exp() * torch.where(logits > NEG / 2, logp_all, torch.zeros_like(logp_all))).sum(-1)
            seg, sample = b.graph, a
        else:
            if stage == ATTRIBUTE:
                mean, log_std = self._attr_mean(b), self.attr_log_std
                seg = b.graph
            else:
                mean, log_std = self._ctrl_mean(b), self.ctrl_log_std
                seg = b.graph[b.nonroot]
            if actions is None:
                if deterministic:
                    sample = mean
                else:
                    sample = mean + torch.randn(mean.shape, generator=generator) * torch.exp(log_std)
                a = sample
            else:
                a = torch.from_numpy(np.concatenate(actions).reshape(-1, mean.shape[-1]).astype(np.float32))
                sample = a
            lp = _gauss_logp(mean, log_std.expand_as(mean), a)
            ent = (0.5 + 0.5 * LOG_2PI + log_std).sum().expand(mean.shape[0])
        logp = segment_sum(lp, seg, b.size)
        entropy = segment_sum(ent, seg, b.size)
        out = None
        if actions is None:
            out = self._split(sample.detach(), seg, b.size, stage)
        return logp, entropy, out

    @staticmethod
    def _split(a: torch.Tensor, seg: torch.Tensor, count: int, stage: int) -> list[np.ndarray]:
        counts = torch.bincount(seg, minlength=count).tolist()
        arr = a.numpy().astype(np.int64 if stage == SKELETON else np.float32)
        return list(np.split(arr, np.cumsum(counts)[:-1]))

    def _by_stage(self, obs: list[dict[str, Any]]) -> dict[int, list[int]]:
        groups: dict[int, list[int]] = {}
        for i, o in enumerate(obs):
            groups.setdefault(int(o["stage"]), []).append(i)
        return groups

    # -- Policy protocol ---------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: list[dict[str, Any]], generator: torch.Generator | None = None,
            deterministic: bool = False) -> tuple[list[np.ndarray], np.ndarray]:
        actions: list[Any] = [None] * len(obs)
        logp = np.zeros(len(obs), np.float32)
        for stage, idx in self._by_stage(obs).items():
            b = _Batch([obs[i] for i in idx])
            lp, _, acts = self._stage_logp(b, stage, None, generator, deterministic)
            assert acts is not None
            for j, i in enumerate(idx):
                actions[i] = acts[j]
            logp[idx] = lp.numpy()
        return actions, logp

    def evaluate(self, obs: list[dict[str, Any]], actions: list[np.ndarray]
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        n = len(obs)
        logp = torch.zeros(n)
        ent = torch.zeros(n)
        for stage, idx in self._by_stage(obs).items():
            b = _Batch([obs[i] for i in idx])
            lp, e, _ = self._stage_logp(b, stage, [actions[i] for i in idx], None, False)
            index = torch.tensor(idx)
            logp = logp.index_put((index,), lp)
            ent = ent.index_put((index,), e)
        return logp, ent, self.value(obs)

    def value(self, obs: list[dict[str, Any]]) -> torch.Tensor:
        return self._value(_Batch(list(obs)))

    def update_normalizer(self, obs: list[dict[str, Any]]) -> None:
        execution = [o for o in obs if int(o["stage"]) == EXECUTION]
        if not execution:
            return
        sim = np.concatenate([o["sim"] for o in execution])
        nonroot = np.concatenate([o["parent"] for o in execution]) >= 0
        r = self.root_features
        self.root_norm.update(sim[~nonroot, :r])
        if nonroot.any():
            self.joint_norm.update(sim[nonroot, r:])

    def policy_parameters(self) -> list[nn.Parameter]:
        mods = (self.skel_gnn, self.skel_head, self.attr_gnn, self.attr_head, self.ctrl_gnn, self.ctrl_head)
        return [p for m in mods for p in m.parameters()] + [self.attr_log_std, self.ctrl_log_std]

    def value_parameters(self) -> list[nn.Parameter]:
        return list(self.value_gnn.parameters()) + list(self.value_mlp.parameters())


def segment_sum_rows(h: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Per-graph sums of node rows: ``[N, F] -> [count, F]``."""
    return torch.zeros(count, h.shape[1], dtype=h.dtype).index_add_(0, segment, h)


def policy_for(spec: Any, **kwargs: Any) -> Transform2ActPolicy:
    """A policy sized for a registered env spec (:class:`anima.design.envs.EnvSpec`)."""
    from anima.design.envs import ROOT_FEATURES

    return Transform2ActPolicy(design_dim=spec.design_dim, sim_dim=spec.sim_dim, attr_dim=spec.space.attr_dim,
                               ctrl_dim=spec.space.hinges_per_joint, num_codes=spec.space.num_codes,
                               root_features=ROOT_FEATURES, **kwargs)
