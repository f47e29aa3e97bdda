"""A GRU conditional VAE over pose-vector sequences: past motion + latent -> future motion.

Reusable for any pose dimension ``V`` and any horizon (it is also the kinematic policy of dual-policy
control). Shapes are batch-major: past ``[B, H, V]``, future ``[B, T, V]``, latent ``[B, n_z]``.

Architecture (thesis ch. 9 with the digest's [C] sizes):

- past encoder: GRU over the past, last hidden state ``h_x``;
- posterior ``q(z | x, c) = N(mu, diag(sigma^2))``: GRU over the future -> ``h_y``;
  MLP(``[h_x, h_y]``) -> linear heads for ``mu`` and ``log sigma^2``;
- prior ``p(z) = N(0, I)``;
- decoder: a GRU cell whose state starts at MLP(``h_x``); step ``t`` reads ``[h_x, z, y_{t-1}]``
  (``y_0`` = last observed pose) and an MLP maps its state to the next pose. With ``residual=True``
  (our default, not the authors') the MLP outputs the change from ``y_{t-1}``, so a zero output means
  "hold the last pose", which trains faster on a small budget.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn


@dataclasses.dataclass(frozen=True)
class CVAEArch:
    """Sizes of a :class:`MotionCVAE` (saved in checkpoints so a model can be rebuilt)."""

    pose_dim: int
    """V, the pose-vector size."""
    nz: int = 128
    """Latent size n_z."""
    hidden: int = 128
    """GRU hidden size of both encoders and the decoder."""
    mlp: tuple[int, ...] = (300, 200)
    """Hidden widths of the posterior MLP and of the decoder-state initializer."""
    dec_mlp: tuple[int, ...] = (256,)
    """Hidden widths of the per-step decoder output MLP (the authors use (300, 200); a narrower one
    halves the decoding cost, which dominates DLow/DSF training on a CPU)."""
    residual: bool = True
    """Decoder predicts pose changes (True) or poses (False)."""


def mlp(sizes: tuple[int, ...], act: type[nn.Module] = nn.Tanh, last_act: bool = True) -> nn.Sequential:
    """Linear layers between consecutive ``sizes`` with ``act`` after each (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(act())
    return nn.Sequential(*layers)


def check_motion(x: torch.Tensor, pose_dim: int, what: str) -> None:
    """Raise ValueError unless ``x`` is a finite ``[B, T, pose_dim]`` tensor."""
    if x.ndim != 3 or x.shape[2] != pose_dim:
        raise ValueError(f"{what} must be [B, T, {pose_dim}] pose vectors, got shape {tuple(x.shape)}")
    if not torch.isfinite(x).all():
        raise ValueError(f"{what} contains NaN or inf")


class MotionCVAE(nn.Module):
    """GRU CVAE: ``decode(encode_past(c), z, c[:, -1], T) -> x``. See the module docstring."""

    def __init__(self, arch: CVAEArch):
        super().__init__()
        self.arch = arch
        v, h, nz = arch.pose_dim, arch.hidden, arch.nz
        self.past_rnn = nn.GRU(v, h, batch_first=True)
        self.future_rnn = nn.GRU(v, h, batch_first=True)
        self.post_mlp = mlp((2 * h, *arch.mlp))
        self.post_mu = nn.Linear(arch.mlp[-1], nz)
        self.post_logvar = nn.Linear(arch.mlp[-1], nz)
        self.dec_init = mlp((h, *arch.mlp, h))
        self.dec_cell = nn.GRUCell(h + nz + v, h)
        self.dec_out = mlp((h, *arch.dec_mlp))
        self.dec_head = nn.Linear(arch.dec_mlp[-1], v)
        if arch.residual:  # start as "hold the last pose"
            nn.init.zeros_(self.dec_head.weight)
            nn.init.zeros_(self.dec_head.bias)

    @property
    def nz(self) -> int:
        return self.arch.nz

    def encode_past(self, past: torch.Tensor) -> torch.Tensor:
        """``[B, H, V]`` -> context ``h_x [B, hidden]``."""
        check_motion(past, self.arch.pose_dim, "past motion")
        _, h = self.past_rnn(past)
        return h[-1]

    def posterior(self, h_x: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``q(z | x, c)``: (``mu [B, n_z]``, ``logvar [B, n_z]``) from context ``h_x`` and ``future [B, T, V]``."""
        check_motion(future, self.arch.pose_dim, "future motion")
        _, h_y = self.future_rnn(future)
        feat = self.post_mlp(torch.cat([h_x, h_y[-1]], dim=1))
        return self.post_mu(feat), self.post_logvar(feat)

    def decode(self, h_x: torch.Tensor, z: torch.Tensor, last_pose: torch.Tensor, t_pred: int) -> torch.Tensor:
        """Roll the decoder out for ``t_pred`` steps.

        Args:
            h_x: ``[B, hidden]`` past context; z: ``[B, n_z]`` latent; last_pose: ``[B, V]`` last observed pose.
        Returns:
            ``[B, t_pred, V]`` future pose vectors.
        """
        cell = self.dec_cell
        h = self.arch.hidden
        # The GRU cell reads [h_x, z, y_{t-1}]; the h_x and z part of its input projection is the same at
        # every step, so it is computed once (same maths as nn.GRUCell, ~25% less work per step).
        w_ctx, w_y = cell.weight_ih[:, : h + self.nz], cell.weight_ih[:, h + self.nz :]
        g_ctx = torch.addmm(cell.bias_ih, torch.cat([h_x, z], dim=1), w_ctx.t())
        state = self.dec_init(h_x)
        y = last_pose
        out = []
        for _ in range(t_pred):
            gi = torch.addmm(g_ctx, y, w_y.t())
            gh = torch.addmm(cell.bias_hh, state, cell.weight_hh.t())
            i_r, i_u, i_n = gi.chunk(3, dim=1)
            h_r, h_u, h_n = gh.chunk(3, dim=1)
            r = torch.sigmoid(i_r + h_r)
            u = torch.sigmoid(i_u + h_u)
            n = torch.tanh(i_n + r * h_n)
            state = n + u * (state - n)
            step = self.dec_head(self.dec_out(state))
            y = y + step if self.arch.residual else step
            out.append(y)
        return torch.stack(out, dim=1)

    def forward(self, past: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Reconstruct ``future`` through the posterior (reparameterized).

        Returns:
            (reconstruction ``[B, T, V]``, ``mu [B, n_z]``, ``logvar [B, n_z]``).
        """
        h_x = self.encode_past(past)
        mu, logvar = self.posterior(h_x, future)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return self.decode(h_x, z, past[:, -1], future.shape[1]), mu, logvar

    def decode_many(self, past: torch.Tensor, z: torch.Tensor, t_pred: int) -> torch.Tensor:
        """Decode ``K`` latents per context.

        Args:
            past: ``[B, H, V]``; z: ``[B, K, n_z]``.
        Returns:
            ``[B, K, t_pred, V]``.
        """
        b, k, _ = z.shape
        h_x = self.encode_past(past)
        h_rep = h_x.repeat_interleave(k, dim=0)
        last = past[:, -1].repeat_interleave(k, dim=0)
        x = self.decode(h_rep, z.reshape(b * k, -1), last, t_pred)
        return x.reshape(b, k, t_pred, -1)

    @torch.no_grad()
    def sample(self, past: torch.Tensor, k: int, t_pred: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``K`` futures per context with ``z ~ N(0, I)`` (random prior sampling): ``[B, K, t_pred, V]``."""
        z = torch.randn(past.shape[0], k, self.nz, generator=generator, dtype=past.dtype, device=past.device)
        return self.decode_many(past, z, t_pred)
