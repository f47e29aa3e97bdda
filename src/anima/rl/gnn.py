"""Graph networks in plain torch for structured policies (no torch_geometric).

- :func:`batch_trees` joins per-sample trees (``parent[n]`` arrays, root first) into one disjoint graph:
  node offsets, an undirected edge index (parent->child and child->parent) and a node-to-graph index.
- :class:`GraphConv`: ``h_u' = W_1 h_u + W_2 * sum_{v in N(u)} h_v`` (sum aggregation, with bias), the
  message sum done with ``index_add_``.
- :class:`GNN`: an input linear layer then GraphConv layers (ReLU after each); ``message_passing=False``
  swaps each GraphConv for a per-node linear layer of the same width (the "no GNN" ablation).
- :class:`JointGroups` / :class:`IndexLinear`: layers with separate weights per integer index (the
  joint-specialised MLP), applied as grouped matmuls (``torch.bmm`` over blocks of nodes sharing an index).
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


class JointGroups:
    """Nodes grouped by joint index for grouped matmuls (the joint-specialised MLP).

    Nodes with the same index form a group; each group is cut into blocks of at most ``block`` rows, and a
    ``[N, F]`` tensor is laid out as ``[K, block, F]`` (:meth:`pad`), so every layer with per-index weights
    is one ``torch.bmm`` over the K blocks (each block with its index's weights), however the nodes mix.
    Blocks bound the padding: at most ``block - 1`` empty rows per group.
    """

    def __init__(self, index: torch.Tensor, block: int = 256):
        uniq, inverse, counts = torch.unique(index, return_inverse=True, return_counts=True)
        n = index.shape[0]
        order = torch.argsort(inverse, stable=True)
        starts = torch.cumsum(counts, 0) - counts
        rank = torch.empty(n, dtype=torch.int64)
        rank[order] = torch.arange(n) - starts[inverse[order]]
        self.block = int(min(block, int(counts.max()) if n else 1))
        blocks = (counts + self.block - 1) // self.block
        first = torch.cumsum(blocks, 0) - blocks
        self.row = first[inverse] + rank // self.block  # [N] block of each node
        self.col = rank % self.block  # [N] row within the block
        self.block_index = uniq.repeat_interleave(blocks)  # [K] joint index of each block
        self.num_blocks = int(blocks.sum())

    def pad(self, x: torch.Tensor) -> torch.Tensor:
        """``[N, F] -> [K, block, F]`` (empty rows are zero)."""
        out = x.new_zeros(self.num_blocks, self.block, x.shape[-1])
        return out.index_put((self.row, self.col), x)

    def unpad(self, y: torch.Tensor) -> torch.Tensor:
        """``[K, block, F] -> [N, F]``."""
        return y[self.row, self.col]


class IndexLinear(nn.Module):
    """``y_i = W[idx_i] x_i + b[idx_i]``: one weight matrix per index in ``[0, num_index)``.

    Initialised as one shared layer (PyTorch's default uniform init) copied to every index and scaled by
    ``scale`` (0.1 for output layers: near-zero initial outputs); biases copied too, or zero when
    ``zero_bias``. Applied to blocks laid out by :class:`JointGroups` (one ``bmm``).
    """

    def __init__(self, in_dim: int, out_dim: int, num_index: int, scale: float = 1.0, zero_bias: bool = False):
        super().__init__()
        base = nn.Linear(in_dim, out_dim)
        self.weight = nn.Parameter(base.weight.detach().clone().unsqueeze(0).repeat(num_index, 1, 1) * scale)
        bias = torch.zeros(out_dim) if zero_bias else base.bias.detach().clone()
        self.bias = nn.Parameter(bias.unsqueeze(0).repeat(num_index, 1))

    def forward(self, blocks: torch.Tensor, groups: JointGroups) -> torch.Tensor:
        """``blocks`` ``[K, block, in]`` (see :meth:`JointGroups.pad`) -> ``[K, block, out]``."""
        weight = self.weight.index_select(0, groups.block_index)  # [K, out, in]
        bias = self.bias.index_select(0, groups.block_index).unsqueeze(1)  # [K, 1, out]
        return torch.baddbmm(bias, blocks, weight.transpose(1, 2))
