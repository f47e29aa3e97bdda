"""Pack many windows (scenes) into one padded batch, grouped by agent count so little is padding."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from anima.traj.data import Window, rotate


@dataclass
class Batch:
    """A padded batch: ``obs`` [B, N, H, 2] and ``fut`` [B, N, T, 2] meters, ``valid`` [B, N] bool.

    Padded agent slots copy agent 0 of their window (so no extreme coordinates enter the network) and
    are excluded everywhere through ``valid``.
    """

    obs: torch.Tensor
    fut: torch.Tensor
    valid: torch.Tensor

    @property
    def num_agents(self) -> int:
        return int(self.valid.sum())


def plan_batches(sizes: np.ndarray, agents_per_batch: int, rng: np.random.Generator | None) -> list[np.ndarray]:
    """Group window indices so that (windows in batch) x (largest agent count) <= ``agents_per_batch``.

    Windows are sorted by agent count (random tie-break when ``rng`` is given) and cut greedily; the
    batch order is then shuffled by ``rng``. A window larger than the budget gets a batch of its own.
    """
    sizes = np.asarray(sizes)
    tie = rng.random(len(sizes)) if rng is not None else np.arange(len(sizes))
    order = np.lexsort((tie, sizes))
    batches, current, largest = [], [], 0
    for i in order:
        new_largest = max(largest, int(sizes[i]))
        if current and (len(current) + 1) * new_largest > agents_per_batch:
            batches.append(np.asarray(current))
            current, new_largest = [], int(sizes[i])
        current.append(int(i))
        largest = new_largest
    if current:
        batches.append(np.asarray(current))
    if rng is not None:
        perm = rng.permutation(len(batches))
        batches = [batches[j] for j in perm]
    return batches


def collate(
    windows: list[Window],
    max_agents: int | None = None,
    rng: np.random.Generator | None = None,
    rotate_scenes: bool = False,
    with_future: bool = True,
) -> Batch:
    """Stack windows into a :class:`Batch`.

    ``max_agents`` keeps a random subset (without replacement, needs ``rng``) of larger windows;
    ``rotate_scenes`` rotates each window by a uniform angle in [0, 2 pi) (training augmentation).
    With ``with_future=False`` the future is never read and ``fut`` is empty, which is what inference uses.
    """
    obs_list, fut_list = [], []
    for w in windows:
        obs, fut = w.obs, w.fut if with_future else None
        if max_agents is not None and w.num_agents > max_agents:
            keep = np.sort(rng.choice(w.num_agents, size=max_agents, replace=False))
            obs, fut = obs[keep], None if fut is None else fut[keep]
        if rotate_scenes:
            angle = float(rng.uniform(0.0, 2.0 * np.pi))
            obs, fut = rotate(obs, angle), None if fut is None else rotate(fut, angle)
        obs_list.append(obs)
        fut_list.append(fut)
    b, n = len(obs_list), max(o.shape[0] for o in obs_list)
    h = obs_list[0].shape[1]
    t = fut_list[0].shape[1] if with_future else 0
    obs_arr = np.empty((b, n, h, 2), np.float32)
    fut_arr = np.empty((b, n, t, 2), np.float32)
    valid = np.zeros((b, n), bool)
    for i, (o, f) in enumerate(zip(obs_list, fut_list, strict=True)):
        m = o.shape[0]
        obs_arr[i, :m], obs_arr[i, m:] = o, o[:1]
        if with_future:
            fut_arr[i, :m], fut_arr[i, m:] = f, f[:1]
        valid[i, :m] = True
    return Batch(torch.from_numpy(obs_arr), torch.from_numpy(fut_arr), torch.from_numpy(valid))
