"""AgentFormer (thesis ch. 10): agent-aware Transformer CVAE and the DLow-style trajectory sampler.

Sequences are flattened time-major over a padded batch of scenes: element ``i = t * N + n`` is agent n at
time block t, so its agent index is ``i mod N`` and its time block ``i // N`` (digest §10.1.2). Every
module takes ``valid`` [B, N] (True for real agents, False for padding) so that many scenes with
different agent counts share one forward pass.

Units: the model works in normalized coordinates, ``(position - scene origin) / traj_scale``; the scene
origin is the mean of all valid agents' observed positions ([C] ``scene_orig_all_past``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from anima.traj.config import ModelConfig

NEG_INF = float("-inf")


# ---------------------------------------------------------------------------------------------------------
# masks and encodings
# ---------------------------------------------------------------------------------------------------------
def agent_index(length: int, num_agents: int, device: torch.device | None = None) -> Tensor:
    """Agent index ``i mod N`` of each element of a flattened time-major sequence, [length] long."""
    return torch.arange(length, device=device) % num_agents


def same_agent_mask(len_q: int, len_k: int, num_agents: int, device: torch.device | None = None) -> Tensor:
    """M[i, j] = 1(i mod N == j mod N): [len_q, len_k] bool, True where query and key are one agent."""
    qa = agent_index(len_q, num_agents, device)
    ka = agent_index(len_k, num_agents, device)
    return qa[:, None] == ka[None, :]


def causal_block_mask(num_blocks: int, num_agents: int, device: torch.device | None = None) -> Tensor:
    """Additive [L, L] mask (L = blocks * N): 0 where key block <= query block, -inf after it.

    Queries of time block t see every agent at blocks <= t, block t included (digest §10.1.11).
    """
    block = torch.arange(num_blocks * num_agents, device=device) // num_agents
    allowed = block[None, :] <= block[:, None]
    return torch.zeros(allowed.shape, device=device).masked_fill(~allowed, NEG_INF)


def key_padding_mask(valid: Tensor, num_blocks: int) -> Tensor:
    """Additive [B, 1, 1, blocks * N] mask: -inf on the keys of padded agents (``valid`` is [B, N])."""
    keys = valid.repeat(1, num_blocks)  # time-major: block t holds agents 0..N-1
    return torch.zeros(keys.shape, device=valid.device).masked_fill(~keys, NEG_INF)[:, None, None, :]


def time_encoding(index: Tensor, dim: int) -> Tensor:
    """Sinusoidal time code tau(k) = sin(t / 10000^(k/d)) for even k, cos(t / 10000^((k-1)/d)) for odd k.

    index: [L] time indices (float or long). Returns [L, dim].
    """
    k = torch.arange(0, dim, 2, device=index.device, dtype=torch.float32)
    freq = torch.exp(-math.log(10000.0) * k / dim)
    angle = index.float()[:, None] * freq[None, :]
    out = torch.zeros(index.shape[0], dim, device=index.device)
    out[:, 0::2] = torch.sin(angle)
    out[:, 1::2] = torch.cos(angle[:, : dim // 2])
    return out


class TimeEncoder(nn.Module):
    """xbar = W2 [W1 x ; tau(t)] followed by dropout (thesis eq. for the time encoder)."""

    def __init__(self, in_dim: int, d_model: int, dropout: float):
        super().__init__()
        self.inp = nn.Linear(in_dim, d_model)
        self.out = nn.Linear(2 * d_model, d_model)
        self.drop = nn.Dropout(dropout)
        self.d_model = d_model

    def forward(self, x: Tensor, time_index: Tensor) -> Tensor:
        """x: [B, L, in_dim], time_index: [L]. Returns [B, L, d_model]."""
        tau = time_encoding(time_index, self.d_model).expand(x.shape[0], -1, -1)
        return self.drop(self.out(torch.cat([self.inp(x), tau], dim=-1)))


# ---------------------------------------------------------------------------------------------------------
# agent-aware attention and the transformer layers
# ---------------------------------------------------------------------------------------------------------
class AgentAwareAttention(nn.Module):
    """softmax((M .* Q_s K_s^T + (1 - M) .* Q_o K_o^T) / sqrt(d_head) + mask) V, multi-head.

    M[i, j] = 1 when query i and key j belong to the same agent (``i mod N == j mod N``). Values share one
    projection. With ``agent_aware=False`` only the "other" projections exist: plain multi-head attention
    (the "w/o AA attention" ablation). Inputs may carry any leading dims ([..., L, d]); projected keys
    (:meth:`project_kv`) can be computed once and reused, which the autoregressive decoder does.
    """

    def __init__(self, d_model: int, num_heads: int, dropout: float, agent_aware: bool = True):
        super().__init__()
        if d_model % num_heads:
            raise ValueError(f"d_model {d_model} is not a multiple of num_heads {num_heads}")
        self.h, self.dh, self.agent_aware = num_heads, d_model // num_heads, agent_aware
        self.q_other = nn.Linear(d_model, d_model)
        self.k_other = nn.Linear(d_model, d_model)
        if agent_aware:
            self.q_self = nn.Linear(d_model, d_model)
            self.k_self = nn.Linear(d_model, d_model)
        self.v = nn.Linear(d_model, d_model)
        self.o = nn.Linear(d_model, d_model)

    def _heads(self, x: Tensor) -> Tensor:
        *lead, length, _ = x.shape
        return x.view(*lead, length, self.h, self.dh).transpose(-2, -3)  # [..., h, L, dh]

    def project_kv(self, kv: Tensor) -> tuple[Tensor | None, Tensor, Tensor]:
        """Keys and values in head layout: (K_self or None, K_other, V), each [..., h, Lk, dh]."""
        ks = self._heads(self.k_self(kv)) if self.agent_aware else None
        return ks, self._heads(self.k_other(kv)), self._heads(self.v(kv))

    def scores(self, q: Tensor, keys: tuple[Tensor | None, Tensor, Tensor], num_agents: int) -> Tensor:
        """Unmasked logits A / sqrt(d_head): q [..., Lq, d] -> [..., h, Lq, Lk]."""
        ks, ko, _ = keys
        scale = 1.0 / math.sqrt(self.dh)
        other = self._heads(self.q_other(q)) @ ko.transpose(-1, -2)
        if not self.agent_aware:
            return other * scale
        same = self._heads(self.q_self(q)) @ ks.transpose(-1, -2)
        m = same_agent_mask(q.shape[-2], ko.shape[-2], num_agents, q.device)
        return torch.where(m, same, other) * scale

    def attend(
        self, q: Tensor, keys: tuple[Tensor | None, Tensor, Tensor], num_agents: int, mask: Tensor | None
    ) -> Tensor:
        """Attention of q [..., Lq, d] over projected keys; mask additive, broadcastable to the logits."""
        logits = self.scores(q, keys, num_agents)
        if mask is not None:
            logits = logits + mask
        attn = torch.softmax(logits, dim=-1)  # no dropout on the weights: costly on CPU [D]
        out = (attn @ keys[2]).transpose(-2, -3)
        return self.o(out.reshape(*out.shape[:-2], -1))

    def forward(self, q: Tensor, kv: Tensor, num_agents: int, mask: Tensor | None = None) -> Tensor:
        """q: [..., Lq, d], kv: [..., Lk, d]; mask additive, broadcastable to [..., h, Lq, Lk]."""
        return self.attend(q, self.project_kv(kv), num_agents, mask)


class EncoderLayer(nn.Module):
    """Post-LN Transformer encoder layer with agent-aware self-attention."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.attn = AgentAwareAttention(d, cfg.num_heads, cfg.dropout, cfg.agent_aware)
        self.ff = nn.Sequential(nn.Linear(d, cfg.ff_dim), nn.ReLU(), nn.Dropout(cfg.dropout), nn.Linear(cfg.ff_dim, d))
        self.n1, self.n2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop = nn.Dropout(cfg.dropout)

    def forward(self, x: Tensor, num_agents: int, mask: Tensor) -> Tensor:
        x = self.n1(x + self.drop(self.attn(x, x, num_agents, mask)))
        return self.n2(x + self.drop(self.ff(x)))


class DecoderLayer(nn.Module):
    """Post-LN decoder layer: agent-aware self-attention, agent-aware cross-attention to the past, FFN.

    ``forward(x, keys, ...)`` lets the self-attention keys differ from the queries, which is what
    incremental (cached) autoregressive decoding needs: queries are the newest time block, keys are all
    blocks so far.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.self_attn = AgentAwareAttention(d, cfg.num_heads, cfg.dropout, cfg.agent_aware)
        self.cross_attn = AgentAwareAttention(d, cfg.num_heads, cfg.dropout, cfg.agent_aware)
        self.ff = nn.Sequential(nn.Linear(d, cfg.ff_dim), nn.ReLU(), nn.Dropout(cfg.dropout), nn.Linear(cfg.ff_dim, d))
        self.n1, self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop = nn.Dropout(cfg.dropout)

    def forward(
        self, x: Tensor, keys: Tensor, memory: Tensor, num_agents: int, self_mask: Tensor, mem_mask: Tensor
    ) -> Tensor:
        x = self.n1(x + self.drop(self.self_attn(x, keys, num_agents, self_mask)))
        x = self.n2(x + self.drop(self.cross_attn(x, memory, num_agents, mem_mask)))
        return self.n3(x + self.drop(self.ff(x)))

    def step(
        self,
        x: Tensor,
        cache: list[tuple[Tensor | None, Tensor, Tensor]],
        mem_keys: tuple[Tensor | None, Tensor, Tensor],
        num_agents: int,
        self_mask: Tensor,
        mem_mask: Tensor,
    ) -> Tensor:
        """One autoregressive step: x [..., N, d] is the newest block; its projected keys join ``cache``.

        ``mem_keys`` are the cross-attention keys of the memory, projected once per decoding.
        """
        cache.append(self.self_attn.project_kv(x))
        keys = tuple(None if c[0] is None else torch.cat(c, dim=-2) for c in zip(*cache, strict=True))
        x = self.n1(x + self.drop(self.self_attn.attend(x, keys, num_agents, self_mask)))
        x = self.n2(x + self.drop(self.cross_attn.attend(x, mem_keys, num_agents, mem_mask)))
        return self.n3(x + self.drop(self.ff(x)))


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(in_dim, h), nn.ReLU()]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def flatten_time_major(x: Tensor) -> Tensor:
    """[B, N, T, d] -> [B, T * N, d] with element t * N + n = agent n at step t."""
    b, n, t, d = x.shape
    return x.transpose(1, 2).reshape(b, t * n, d)


def unflatten_time_major(x: Tensor, num_agents: int) -> Tensor:
    """[B, T * N, d] -> [B, N, T, d]."""
    b, length, d = x.shape
    return x.view(b, length // num_agents, num_agents, d).transpose(1, 2)


def agent_pool(x: Tensor, num_agents: int) -> Tensor:
    """Agent-wise mean over time blocks: [B, T * N, d] -> [B, N, d]."""
    return unflatten_time_major(x, num_agents).mean(dim=2)


# ---------------------------------------------------------------------------------------------------------
# the CVAE
# ---------------------------------------------------------------------------------------------------------
def diag_gaussian_kl(mu_q: Tensor, logvar_q: Tensor, mu_p: Tensor, logvar_p: Tensor) -> Tensor:
    """KL(N(mu_q, e^logvar_q) || N(mu_p, e^logvar_p)), summed over the last dim. Shapes [..., d] -> [...]."""
    return 0.5 * (logvar_p - logvar_q + (logvar_q.exp() + (mu_q - mu_p) ** 2) / logvar_p.exp() - 1.0).sum(-1)


class AgentFormer(nn.Module):
    """Past encoder, prior, future encoder (posterior) and autoregressive decoder (digest §10.1.8-11)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.past_embed = TimeEncoder(4, d, cfg.dropout)  # normalized position + velocity
        self.encoder = nn.ModuleList(EncoderLayer(cfg) for _ in range(cfg.num_layers))
        self.prior_head = nn.Linear(d, 2 * cfg.z_dim)  # [C] a single linear layer on the pooled context
        self.fut_embed = TimeEncoder(4, d, cfg.dropout)
        self.fut_encoder = nn.ModuleList(DecoderLayer(cfg) for _ in range(cfg.num_layers))
        self.post_head = mlp(d, cfg.mlp_hidden, 2 * cfg.z_dim)
        self.dec_embed = TimeEncoder(2 + cfg.z_dim, d, cfg.dropout)
        self.decoder = nn.ModuleList(DecoderLayer(cfg) for _ in range(cfg.num_layers))
        self.out_head = mlp(d, cfg.mlp_hidden, 2)

    # -- inputs -------------------------------------------------------------------------------------------
    def normalize(self, obs: Tensor, valid: Tensor) -> tuple[Tensor, Tensor]:
        """Scene origin [B, 1, 1, 2] (mean of valid observed positions) and the model's past features.

        obs: [B, N, H, 2] meters. Returns (origin, features [B, N, H, 4]) with features = normalized
        position and velocity (first velocity repeated from the second).
        """
        w = valid[:, :, None, None].float()
        origin = (obs * w).sum(dim=(1, 2), keepdim=True) / (w.sum(dim=(1, 2), keepdim=True) * obs.shape[2])
        pos = (obs - origin) / self.cfg.traj_scale
        vel = torch.diff(pos, dim=2)
        vel = torch.cat([vel[:, :, :1], vel], dim=2)
        return origin, torch.cat([pos, vel], dim=-1) * w

    def encode_past(self, obs: Tensor, valid: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """obs [B, N, H, 2] meters -> (origin [B,1,1,2], context C [B, H*N, d], past-key mask)."""
        _, n, h, _ = obs.shape
        origin, feats = self.normalize(obs, valid)
        x = self.past_embed(flatten_time_major(feats), torch.arange(h, device=obs.device).repeat_interleave(n))
        mem_mask = key_padding_mask(valid, h)
        for layer in self.encoder:
            x = layer(x, n, mem_mask)
        return origin, x, mem_mask

    def prior(self, context: Tensor, num_agents: int) -> tuple[Tensor, Tensor]:
        """p(z_n | X): (mu, logvar), each [B, N, z_dim]."""
        mu, logvar = self.prior_head(agent_pool(context, num_agents)).chunk(2, dim=-1)
        return mu, logvar

    def posterior(
        self, fut: Tensor, obs_last: Tensor, origin: Tensor, context: Tensor, valid: Tensor, mem_mask: Tensor
    ) -> tuple[Tensor, Tensor]:
        """q(z_n | Y, X): fut [B, N, T, 2] meters -> (mu, logvar) [B, N, z_dim] (joint over agents)."""
        _, n, t, _ = fut.shape
        pos = (fut - origin) / self.cfg.traj_scale
        prev = torch.cat([(obs_last[:, :, None] - origin) / self.cfg.traj_scale, pos[:, :, :-1]], dim=2)
        feats = torch.cat([pos, pos - prev], dim=-1) * valid[:, :, None, None].float()
        h = self.cfg.obs_len
        tidx = (h + torch.arange(t, device=fut.device)).repeat_interleave(n)  # continuous index H + t [D]
        y = self.fut_embed(flatten_time_major(feats), tidx)
        self_mask = key_padding_mask(valid, t)
        for layer in self.fut_encoder:
            y = layer(y, y, context, n, self_mask, mem_mask)
        mu, logvar = self.post_head(agent_pool(y, n)).chunk(2, dim=-1)
        return mu, logvar

    # -- decoding -----------------------------------------------------------------------------------------
    def decode(
        self,
        z: Tensor,
        obs_last: Tensor,
        origin: Tensor,
        context: Tensor,
        valid: Tensor,
        mem_mask: Tensor,
        pred_len: int,
    ) -> Tensor:
        """Autoregressive decoding of K latent sets; returns the forecast [K, B, N, pred_len, 2] meters.

        z: [K, B, N, z_dim]; obs_last: [B, N, 2] meters (current positions); context [B, H*N, d] is
        shared by the K samples (its keys are projected once). Block 0 is the current position, block t
        the prediction for step t; block t attends to all agents at blocks <= t, whose projected keys are
        cached. Each output is an offset from the agent's current position. Fed-back positions are
        detached ([C] ``ar_detach``). Equal to :meth:`decode_full` fed with its own outputs (tested).
        """
        k, b, n, _ = z.shape
        scale = self.cfg.traj_scale
        cur = ((obs_last - origin[:, 0]) / scale).expand(k, -1, -1, -1)  # [K, B, N, 2] normalized
        mem_keys = [layer.cross_attn.project_kv(context) for layer in self.decoder]
        caches: list[list] = [[] for _ in self.decoder]
        feed = cur
        outs = []
        h0 = self.cfg.obs_len - 1
        key_mask_block = key_padding_mask(valid, 1)  # [B, 1, 1, N]
        for step in range(pred_len):
            tidx = torch.full((n,), h0 + step, device=z.device)
            x = self.dec_embed(torch.cat([feed, z], dim=-1).flatten(0, 1), tidx).view(k, b, n, -1)
            self_mask = key_mask_block.repeat(1, 1, 1, step + 1)
            for layer, cache, mk in zip(self.decoder, caches, mem_keys, strict=True):
                x = layer.step(x, cache, mk, n, self_mask, mem_mask)
            pred = self.out_head(x) + cur
            outs.append(pred)
            feed = pred.detach()
        return torch.stack(outs, dim=3) * scale + origin

    def decode_full(
        self,
        feeds: Tensor,
        z: Tensor,
        origin: Tensor,
        context: Tensor,
        valid: Tensor,
        mem_mask: Tensor,
    ) -> Tensor:
        """One non-incremental pass with the causal block mask (reference for :meth:`decode`).

        feeds: [B, N, T, 2] normalized positions of blocks 0..T-1. Returns raw outputs [B, N, T, 2] meters.
        """
        _, n, t, _ = feeds.shape
        inp = torch.cat([feeds, z[:, :, None].expand(-1, -1, t, -1)], dim=-1)
        tidx = (self.cfg.obs_len - 1 + torch.arange(t, device=z.device)).repeat_interleave(n)
        x = self.dec_embed(flatten_time_major(inp), tidx)
        self_mask = causal_block_mask(t, n, z.device)[None, None] + key_padding_mask(valid, t)
        for layer in self.decoder:
            x = layer(x, x, context, n, self_mask, mem_mask)
        out = unflatten_time_major(self.out_head(x), n) + feeds[:, :, :1]
        return out * self.cfg.traj_scale + origin


class TrajectorySampler(nn.Module):
    """DLow-style sampler (digest §10.1.13): z_n^(k) = A_n^(k) * eps + b_n^(k), A diagonal.

    A and b come from an MLP on the agent-pooled past context; ``eps`` [B, z_dim] is shared by all agents
    and all k ([C] ``share_eps``). With ``use_mean`` z = b ([C] ``train_w_mean``).
    """

    def __init__(self, cfg: ModelConfig, num_samples: int):
        super().__init__()
        self.k, self.z_dim = num_samples, cfg.z_dim
        self.net = mlp(cfg.d_model, cfg.mlp_hidden, 2 * num_samples * cfg.z_dim)

    def forward(self, pooled: Tensor, eps: Tensor | None) -> tuple[Tensor, Tensor, Tensor]:
        """pooled [B, N, d] -> (z, A, b), each [K, B, N, z_dim]; eps [B, z_dim] or None for z = b."""
        b, n, _ = pooled.shape
        a, bias = self.net(pooled).view(b, n, 2, self.k, self.z_dim).permute(2, 3, 0, 1, 4)
        z = bias if eps is None else a * eps[None, :, None, :] + bias
        return z, a, bias
