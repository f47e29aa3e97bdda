"""Graph networks in plain torch for structured policies (no torch_geometric).

- :func:`batch_trees` joins per-sample trees (``parent[n]`` arrays, root first) into one disjoint graph:
  node offsets, an undirected edge index (parent->child and child->parent) and a node-to-graph index.
- :class:`GraphConv`: ``h_u' = W_1 h_u + W_2 * sum_{v in N(u)} h_v`` (sum aggregation, with bias), the
  message sum done with ``index_add_``.
- :class:`GNN`: an input linear layer then GraphConv layers (ReLU after each); ``message_passing=False``
  swaps each GraphConv for a per-node linear layer of the same width (the "no GNN" ablation).
- :class:`IndexLinear`: a linear layer with separate weights per integer index (joint-specialised heads).
- :func:`segment_sum`: per-graph sums of per-node values (log-probabilities, entropies).

Every op is permutation-equivariant over nodes (relabel the nodes, the outputs relabel the same way), except
:class:`IndexLinear`, which is keyed on the index each node carries with it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


def batch_trees(parents: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(edge_index[2, E] int64, graph[N] int64, offsets[B] int64)`` for B trees given as parent arrays.

    ``edge_index[0]`` are sources, ``edge_index[1]`` targets; each tree edge appears in both directions.
    """
    sizes = np.fromiter((len(p) for p in parents), np.int64, len(parents))
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    par = np.concatenate(parents).astype(np.int64)
    off = np.repeat(offsets, sizes)
    child = np.flatnonzero(par >= 0)
    src = par[child] + off[child]
    edges = np.stack([np.concatenate([src, child]), np.concatenate([child, src])])
    graph = np.repeat(np.arange(len(parents), dtype=np.int64), sizes)
    return torch.from_numpy(edges), torch.from_numpy(graph), torch.from_numpy(offsets)


def segment_sum(values: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """``out[g] = sum of values[i] with segment[i] == g``; ``values`` ``[N]`` -> ``[count]``."""
    out = torch.zeros(count, dtype=values.dtype, device=values.device)
    return out.index_add_(0, segment, values)


class GraphConv(nn.Module):
    """``h_u' = lin_self(h_u) + lin_nbr(sum_{v: (v -> u) in edges} h_v)``."""

    def __init__(self, in_dim: int, out_dim: int):
        super().__init__()
        self.lin_self = nn.Linear(in_dim, out_dim)
        self.lin_nbr = nn.Linear(in_dim, out_dim, bias=False)

    def forward(self, h: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
        src, dst = edge_index[0], edge_index[1]
        agg = torch.zeros_like(h).index_add_(0, dst, h.index_select(0, src))
        return self.lin_self(h) + self.lin_nbr(agg)


class GNN(nn.Module):
    """``in_fc`` (to ``hidden[0]``) then one GraphConv per entry of ``hidden``, ReLU after each layer."""

    def __init__(self, in_dim: int, hidden: Sequence[int] = (64, 64, 64), message_passing: bool = True):
        super().__init__()
        self.message_passing = message_passing
        self.in_fc = nn.Linear(in_dim, hidden[0])
        dims = [hidden[0], *hidden]
        self.layers = nn.ModuleList(
            GraphConv(a, b) if message_passing else nn.Linear(a, b) for a, b in itertools.pairwise(dims)
        )
        self.out_dim = hidden[-1]

    def forward(self, x: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.in_fc(x))
        for layer in self.layers:
            h = torch.relu(layer(h, edge_index) if self.message_passing else layer(h))
        return h


class IndexLinear(nn.Module):
    """``y_i = W[idx_i] x_i + b[idx_i]``: one weight matrix per index in ``[0, num_index)``.

    Initialised as one shared layer (PyTorch's default uniform init) copied to every index and scaled by
    ``scale`` (0.1: near-zero initial outputs), biases zero.
    """

    def __init__(self, in_dim: int, out_dim: int, num_index: int, scale: float = 0.1):
        super().__init__()
        base = nn.Linear(in_dim, out_dim)
        self.weight = nn.Parameter(base.weight.detach().clone().unsqueeze(0).repeat(num_index, 1, 1) * scale)
        self.bias = nn.Parameter(torch.zeros(num_index, out_dim))

    def forward(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        return torch.einsum("noi,ni->no", self.weight.index_select(0, idx), x) + self.bias.index_select(0, idx)
