"""The Transform2Act policy: three stage-specific GNN sub-policies and a design-conditioned GNN value.

Thesis ch. 3 (digest §3): ``pi = pi^s`` (skeleton edits) / ``pi^z`` (attribute changes) / ``pi^e`` (motor
control) by stage; the three share no parameters. Each is a :class:`~anima.rl.gnn.GNN` (input layer, then
GraphConv [64, 64, 64], sum aggregation, ReLU) followed by a joint-specialised MLP (:class:`JSMLP`: every
layer, [128, 128] tanh then the output, has its own weights per joint path code; the output layer is scaled
by 0.1 at init, bias 0), computed as grouped matmuls over the joints present (:class:`~anima.rl.gnn.JointGroups`):

- skeleton: per-node logits over {NoChange, AddJoint, DelJoint}, invalid edits masked out; the sample's
  log-probability is the sum over its nodes;
- attribute: per-node Gaussian mean of the change ``[A]``, learnable log-std shared by all nodes (init -2.3);
- execution (:class:`ExecutionPolicy`, also the exported controller): per-node Gaussian mean of the motor
  controls of the node's hinges (root row ignored), learnable log-std (init 0); its input adds the
  normalised simulation features to the design features;
- value: a GNN over [design features, simulation features (0 outside execution), one-hot stage], read out at
  the root (plus a mean over nodes when message passing is off), then a tanh MLP [512, 256] -> 1.

``use_gnn=False`` is the "Ours w/o GNNs" ablation: every GraphConv becomes a per-node linear layer.

Simulation features are normalised by two running z-filters (root rows, joint rows) over execution samples.
Observations/actions: see :mod:`anima.design.envs`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from anima.rl.gnn import GNN, IndexLinear, JointGroups, batch_trees, segment_sum
from anima.rl.normalize import ObsNormalizer
from anima.rl.policies import LOG_2PI, mlp

SKELETON, ATTRIBUTE, EXECUTION = 0, 1, 2
NEG = -1e9
COMPACT_FORMAT = "anima.design.controller/1"


class JSMLP(nn.Module):
    """Joint-specialised MLP: ``in -> hidden... -> out`` where every layer is an :class:`IndexLinear` keyed
    on the joint path code (tanh between layers; the output layer scaled 0.1 at init, bias 0)."""

    def __init__(self, in_dim: int, out_dim: int, hidden: Sequence[int], num_index: int):
        super().__init__()
        dims = [in_dim, *hidden, out_dim]
        last = len(dims) - 2
        self.layers = nn.ModuleList(
            IndexLinear(a, b, num_index, scale=0.1 if k == last else 1.0, zero_bias=k == last)
            for k, (a, b) in enumerate(itertools.pairwise(dims))
        )

    def forward(self, h: torch.Tensor, groups: JointGroups) -> torch.Tensor:
        """``h[N, in]`` -> ``[N, out]``, node i through the weights of its code."""
        x = groups.pad(h)
        for k, layer in enumerate(self.layers):
            x = layer(x, groups)
            if k < len(self.layers) - 1:
                x = torch.tanh(x)
        return groups.unpad(x)


class _Batch:
    """A list of observations as one disjoint graph (see ``anima.rl.gnn.batch_trees``)."""

    def __init__(self, obs: list[dict[str, Any]]):
        self.size = len(obs)
        self.x = torch.from_numpy(np.concatenate([o["x"] for o in obs]))
        self.edges, self.graph, self.offsets = batch_trees([o["parent"] for o in obs])
        self.code = torch.from_numpy(np.concatenate([o["code"] for o in obs]))
        self.groups = JointGroups(self.code)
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


def _split(a: torch.Tensor, seg: torch.Tensor, count: int, dtype: type) -> list[np.ndarray]:
    counts = torch.bincount(seg, minlength=count).tolist()
    return list(np.split(a.numpy().astype(dtype), np.cumsum(counts)[:-1]))


def _gaussian(mean: torch.Tensor, log_std: torch.Tensor, seg: torch.Tensor, count: int,
              actions: list[np.ndarray] | None, generator: torch.Generator | None, deterministic: bool
              ) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray] | None]:
    """Per-node Gaussians summed per graph: ``(log_prob[count], entropy[count], sampled actions or None)``."""
    if actions is None:
        noise = torch.zeros_like(mean) if deterministic else torch.randn(mean.shape, generator=generator)
        a = mean + noise * torch.exp(log_std)
    else:
        a = torch.from_numpy(np.concatenate(actions).reshape(-1, mean.shape[-1]).astype(np.float32))
    lp = _gauss_logp(mean, log_std.expand_as(mean), a)
    ent = (0.5 + 0.5 * LOG_2PI + log_std).sum().expand(mean.shape[0])
    out = _split(a.detach(), seg, count, np.float32) if actions is None else None
    return segment_sum(lp, seg, count), segment_sum(ent, seg, count), out


class ExecutionPolicy(nn.Module):
    """``pi^e``: GNN + JSMLP over [design features, normalised simulation features] -> per-joint control
    means, a learned log-std; also the controller exported with a design (:meth:`compact_state`)."""

    def __init__(self, design_dim: int, sim_dim: int, ctrl_dim: int, num_codes: int, root_features: int,
                 gnn: Sequence[int], jsmlp: Sequence[int], use_gnn: bool, control_log_std: float,
                 obs_clip: float = 5.0):
        super().__init__()
        self.kwargs = {k: (list(v) if isinstance(v, tuple) else v) for k, v in locals().items()
                       if k not in ("self", "__class__")}
        self.root_features, self.num_codes = root_features, num_codes
        self.gnn = GNN(design_dim + sim_dim, gnn, use_gnn)
        self.head = JSMLP(gnn[-1], ctrl_dim, jsmlp, num_codes)
        self.log_std = nn.Parameter(torch.full((ctrl_dim,), float(control_log_std)))
        self.root_norm = ObsNormalizer(root_features, clip=obs_clip)
        self.joint_norm = ObsNormalizer(sim_dim - root_features, clip=obs_clip)

    def sim_features(self, b: _Batch) -> torch.Tensor:
        """Normalised simulation features ``[N, S]``; zero for nodes of non-execution samples."""
        sim = b.sim()
        r = self.root_features
        out = torch.zeros_like(sim)
        root = ~b.nonroot
        out[root, :r] = self.root_norm(sim[root, :r])
        out[b.nonroot, r:] = self.joint_norm(sim[b.nonroot, r:])
        execution = (b.stage == EXECUTION)[b.graph]
        return out * execution.unsqueeze(-1).to(out.dtype)

    def mean(self, b: _Batch) -> torch.Tensor:
        """Control means of the non-root nodes ``[N - B, ctrl_dim]`` (node order)."""
        h = self.gnn(torch.cat([b.x, self.sim_features(b)], -1), b.edges)
        return self.head(h, b.groups)[b.nonroot]

    def distribution(self, b: _Batch, actions: list[np.ndarray] | None, generator: torch.Generator | None,
                     deterministic: bool) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray] | None]:
        return _gaussian(self.mean(b), self.log_std, b.graph[b.nonroot], b.size, actions, generator,
                         deterministic)

    def update_normalizer(self, execution: list[dict[str, Any]]) -> None:
        if not execution:
            return
        sim = np.concatenate([o["sim"] for o in execution])
        nonroot = np.concatenate([o["parent"] for o in execution]) >= 0
        r = self.root_features
        self.root_norm.update(sim[~nonroot, :r])
        if nonroot.any():
            self.joint_norm.update(sim[nonroot, r:])

    @torch.no_grad()
    def act(self, obs: list[dict[str, Any]], generator: torch.Generator | None = None,
            deterministic: bool = False) -> tuple[list[np.ndarray], np.ndarray]:
        """Controls for execution-stage observations (the same contract as the full policy's ``act``)."""
        if any(int(o["stage"]) != EXECUTION for o in obs):
            raise ValueError("a controller acts only on execution-stage observations")
        lp, _, actions = self.distribution(_Batch(obs), None, generator, deterministic)
        assert actions is not None
        return actions, lp.numpy()

    # -- the exported controller ---------------------------------------------------------------------------
    def _indexed(self, key: str, value: torch.Tensor) -> bool:
        return key.startswith("head.") and value.dim() >= 1 and value.shape[0] == self.num_codes

    def compact_state(self, codes: Sequence[int], half: bool = True) -> dict[str, Any]:
        """The state with only the joint-specialised rows of ``codes`` (the design's joints), float16 weights
        when ``half`` (normaliser statistics stay float64)."""
        keep = torch.as_tensor(sorted(set(int(c) for c in codes)), dtype=torch.int64)
        state: dict[str, Any] = {}
        for key, value in self.state_dict().items():
            if not isinstance(value, torch.Tensor):  # normaliser extra state
                state[key] = value
                continue
            if self._indexed(key, value):
                value = value.index_select(0, keep)
            if half and value.is_floating_point() and "norm" not in key:
                value = value.half()
            state[key] = value.clone()
        return {"format": COMPACT_FORMAT, "kwargs": self.kwargs, "codes": keep, "state": state}

    @classmethod
    def from_compact(cls, payload: dict[str, Any]) -> ExecutionPolicy:
        """Rebuild a controller from :meth:`compact_state` (rows of other codes are zero)."""
        kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in payload["kwargs"].items()}
        policy = cls(**kwargs)
        full = policy.state_dict()
        codes = payload["codes"]
        state = {}
        for key, value in payload["state"].items():
            if not isinstance(value, torch.Tensor):
                state[key] = value
                continue
            value = value.to(full[key].dtype)
            if policy._indexed(key, full[key]):
                rows = torch.zeros_like(full[key])
                rows[codes] = value
                value = rows
            state[key] = value
        policy.load_state_dict(state)
        policy.eval()
        return policy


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
        self.use_gnn = use_gnn
        self.skel_gnn = GNN(design_dim, gnn, use_gnn)
        self.skel_head = JSMLP(gnn[-1], 3, jsmlp, num_codes)
        self.attr_gnn = GNN(design_dim, gnn, use_gnn)
        self.attr_head = JSMLP(gnn[-1], attr_dim, jsmlp, num_codes)
        self.attr_log_std = nn.Parameter(torch.full((attr_dim,), float(attr_log_std)))
        self.control = ExecutionPolicy(design_dim, sim_dim, ctrl_dim, num_codes, root_features, gnn, jsmlp,
                                       use_gnn, control_log_std, obs_clip)
        self.value_gnn = GNN(design_dim + sim_dim + 3, gnn, use_gnn)
        readout = gnn[-1] * (1 if use_gnn else 2)
        self.value_mlp = mlp([readout, *value_hidden, 1], "tanh", out_gain=1.0)

    # -- per-stage outputs ---------------------------------------------------------------------------------
    def _skeleton_logits(self, b: _Batch) -> torch.Tensor:
        logits = self.skel_head(self.skel_gnn(b.x, b.edges), b.groups)
        return torch.where(b.mask(), logits, torch.full_like(logits, NEG))

    def _attr_mean(self, b: _Batch) -> torch.Tensor:
        return self.attr_head(self.attr_gnn(b.x, b.edges), b.groups)

    def _value(self, b: _Batch) -> torch.Tensor:
        stage = nn.functional.one_hot(b.stage, 3).to(b.x.dtype)[b.graph]
        h = self.value_gnn(torch.cat([b.x, self.control.sim_features(b), stage], -1), b.edges)
        feat = h[b.offsets]
        if not self.use_gnn:
            mean = torch.zeros(b.size, h.shape[1], dtype=h.dtype).index_add_(0, b.graph, h) / b.sizes[:, None]
            feat = torch.cat([feat, mean], -1)
        return self.value_mlp(feat).squeeze(-1)

    def _skeleton(self, b: _Batch, actions: list[np.ndarray] | None, generator: torch.Generator | None,
                  deterministic: bool) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray] | None]:
        logits = self._skeleton_logits(b)
        logp_all = torch.log_softmax(logits, -1)
        if actions is not None:
            a = torch.from_numpy(np.concatenate(actions)).long()
        elif deterministic:
            a = logits.argmax(-1)
        else:  # Gumbel-max sampling with the caller's generator
            u = torch.rand(logits.shape, generator=generator).clamp_(1e-10, 1 - 1e-7)
            a = (logits - torch.log(-torch.log(u))).argmax(-1)
        lp = logp_all.gather(-1, a.unsqueeze(-1)).squeeze(-1)
        ent = -(logp_all.exp() * torch.where(logits > NEG / 2, logp_all, torch.zeros_like(logp_all))).sum(-1)
        out = _split(a, b.graph, b.size, np.int64) if actions is None else None
        return segment_sum(lp, b.graph, b.size), segment_sum(ent, b.graph, b.size), out

    def _stage_logp(self, b: _Batch, stage: int, actions: list[np.ndarray] | None,
                    generator: torch.Generator | None, deterministic: bool
                    ) -> tuple[torch.Tensor, torch.Tensor, list[np.ndarray] | None]:
        """``(log_prob[B], entropy[B], sampled actions or None)`` for a batch of one stage."""
        if stage == SKELETON:
            return self._skeleton(b, actions, generator, deterministic)
        if stage == ATTRIBUTE:
            return _gaussian(self._attr_mean(b), self.attr_log_std, b.graph, b.size, actions, generator,
                             deterministic)
        return self.control.distribution(b, actions, generator, deterministic)

    @staticmethod
    def _by_stage(obs: list[dict[str, Any]]) -> dict[int, list[int]]:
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
            lp, _, acts = self._stage_logp(_Batch([obs[i] for i in idx]), stage, None, generator, deterministic)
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
        self.control.update_normalizer([o for o in obs if int(o["stage"]) == EXECUTION])

    def policy_parameters(self) -> list[nn.Parameter]:
        mods = (self.skel_gnn, self.skel_head, self.attr_gnn, self.attr_head, self.control)
        return [p for m in mods for p in m.parameters()] + [self.attr_log_std]

    def value_parameters(self) -> list[nn.Parameter]:
        return list(self.value_gnn.parameters()) + list(self.value_mlp.parameters())


def policy_for(spec: Any, **kwargs: Any) -> Transform2ActPolicy:
    """A policy sized for an env spec (:class:`anima.design.envs.EnvSpec`)."""
    from anima.design.envs import ROOT_FEATURES

    return Transform2ActPolicy(design_dim=spec.design_dim, sim_dim=spec.sim_dim, attr_dim=spec.space.attr_dim,
                               ctrl_dim=spec.space.hinges_per_joint, num_codes=spec.space.num_codes,
                               root_features=ROOT_FEATURES, **kwargs)
