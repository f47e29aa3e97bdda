"""DSF: a deterministic Diversity Sampling Function over a frozen CVAE decoder (thesis ch. 8).

``S_gamma(c)`` maps a context to ``N`` latent codes; decoded, they form the DPP ground set. Training
maximizes the DPP expected cardinality (:func:`anima.forecast.losses.dpp_diversity_loss`); at test time
:func:`greedy_dpp_map` picks a non-redundant subset.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from anima.forecast.cvae import check_motion, mlp
from anima.forecast.dlow import mlp_widths


@dataclasses.dataclass(frozen=True)
class DSFArch:
    """Sizes of a :class:`DSFNet`."""

    pose_dim: int
    nz: int = 128
    n: int = 50
    """Sampling budget N (codes per context)."""
    hidden: int = 128
    mlp: tuple[int, ...] = (256,)
    """Hidden widths (tanh) between the GRU and the code head."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "mlp", mlp_widths(self.mlp))


class DSFNet(nn.Module):
    """``S_gamma(c) -> Z [B, N, n_z]``: GRU over the past, an MLP, one linear head of size ``N * n_z``."""

    def __init__(self, arch: DSFArch, init_seed: int = 0):
        super().__init__()
        self.arch = arch
        self.rnn = nn.GRU(arch.pose_dim, arch.hidden, batch_first=True)
        self.body = mlp((arch.hidden, *arch.mlp))
        self.head = nn.Linear(arch.mlp[-1], arch.n * arch.nz)
        # Start from N prior draws (so the ground set starts as N random CVAE samples); the head weights keep
        # their default scale so the codes depend on the context from the start.
        gen = torch.Generator().manual_seed(init_seed)
        with torch.no_grad():
            self.head.bias.copy_(torch.randn(arch.n * arch.nz, generator=gen))

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        """``past [B, H, V]`` -> codes ``[B, N, n_z]``."""
        check_motion(past, self.arch.pose_dim, "past motion")
        _, h = self.rnn(past)
        return self.head(self.body(h[-1])).reshape(past.shape[0], self.arch.n, self.arch.nz)


def greedy_dpp_map(kernel: np.ndarray, max_items: int | None = None) -> list[int]:
    """Greedy DPP MAP inference (Alg. 2): add ``argmax_x log det(L_{Y u {x}})`` while the gain is >= 0.

    Args:
        kernel: ``[N, N]`` symmetric PSD L-ensemble (float64 recommended).
        max_items: optional cap on the subset size.
    Returns:
        Selected indices in the order they were picked (``log det`` of the empty set is 0).
    """
    kernel = np.asarray(kernel, dtype=np.float64)
    if kernel.ndim != 2 or kernel.shape[0] != kernel.shape[1]:
        raise ValueError(f"kernel must be square [N, N], got shape {kernel.shape}")
    n = kernel.shape[0]
    cap = n if max_items is None else min(n, max_items)
    chosen: list[int] = []
    current = 0.0
    while len(chosen) < cap:
        best, best_val = -1, -np.inf
        for i in range(n):
            if i in chosen:
                continue
            idx = [*chosen, i]
            sign, logdet = np.linalg.slogdet(kernel[np.ix_(idx, idx)])
            val = logdet if sign > 0 else -np.inf
            if val > best_val:
                best, best_val = i, val
        if best < 0 or best_val - current < 0:
            break
        chosen.append(best)
        current = best_val
    return chosen
