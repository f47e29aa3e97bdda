"""DLow: K context-conditioned affine latent maps over a frozen CVAE decoder (thesis ch. 9).

One shared ``eps ~ N(0, I_{n_z})`` per context goes through ``K`` maps ``z_k = a_k(c) * eps + b_k(c)``
(diagonal ``A_k = diag(a_k)``, raw values, as in the digest), giving ``K`` correlated latents that the CVAE
decodes into ``K`` futures in one pass. Trained with :func:`anima.forecast.losses.diversity_energy`,
:func:`~anima.forecast.losses.recon_energy` and :func:`~anima.forecast.losses.dlow_kl`.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from anima.forecast.cvae import check_motion, mlp


def mlp_widths(widths: int | tuple[int, ...]) -> tuple[int, ...]:
    """Hidden widths as a tuple (checkpoints written before issue 11 stored one int)."""
    return (widths,) if isinstance(widths, int) else tuple(widths)


@dataclasses.dataclass(frozen=True)
class DLowArch:
    """Sizes of a :class:`DLowQNet`."""

    pose_dim: int
    nz: int = 128
    k: int = 50
    """Number of maps K."""
    hidden: int = 128
    """GRU hidden size over the past."""
    mlp: tuple[int, ...] = (256,)
    """Hidden widths (tanh) between the GRU and the A and b heads (authors: (1024, 512))."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "mlp", mlp_widths(self.mlp))


class DLowQNet(nn.Module):
    """``Q_gamma(c) -> (a [B, K, n_z], b [B, K, n_z])``: GRU over the past, an MLP, two linear heads."""

    def __init__(self, arch: DLowArch, init_seed: int = 0):
        super().__init__()
        self.arch = arch
        self.rnn = nn.GRU(arch.pose_dim, arch.hidden, batch_first=True)
        self.body = mlp((arch.hidden, *arch.mlp))
        self.head_a = nn.Linear(arch.mlp[-1], arch.k * arch.nz)
        self.head_b = nn.Linear(arch.mlp[-1], arch.k * arch.nz)
        # Start near K independent prior-like maps: a ~ 1, b spread out. All-equal b would give K identical
        # samples, where the diversity energy has zero gradient (a symmetric saddle). The head weights keep
        # their default scale: shrinking them made the maps start (and stay) blind to the context.
        gen = torch.Generator().manual_seed(init_seed)
        with torch.no_grad():
            self.head_a.bias.fill_(1.0)
            self.head_b.bias.copy_(0.5 * torch.randn(arch.k * arch.nz, generator=gen))

    def forward(self, past: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``past [B, H, V]`` -> (``a``, ``b``), each ``[B, K, n_z]``."""
        check_motion(past, self.arch.pose_dim, "past motion")
        _, h = self.rnn(past)
        feat = self.body(h[-1])
        shape = (past.shape[0], self.arch.k, self.arch.nz)
        return self.head_a(feat).reshape(shape), self.head_b(feat).reshape(shape)


def dlow_latents(a: torch.Tensor, b: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
    """``z_k = a_k * eps + b_k``: ``a, b [B, K, n_z]``, shared ``eps [B, n_z]`` -> ``[B, K, n_z]``."""
    return a * eps[:, None, :] + b
