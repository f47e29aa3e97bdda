"""Running mean / variance (the "z-filter") for observation normalisation.

Statistics are kept in float64 (sums over millions of samples lose precision in float32) and merged with the
parallel form of Welford's algorithm (Chan et al. 1979), so partial statistics from several rollout workers,
or from several batches, combine into exactly the statistics of the concatenated data. Normalised output is
float32: ``clip((x - mean) / sqrt(var + eps), -clip, clip)``.

:class:`RunningMeanStd` is plain numpy (picklable, cheap to ship between processes).
:class:`ObsNormalizer` wraps it as a ``torch.nn.Module`` whose float32 buffers follow the float64 statistics;
the float64 statistics ride along in the module's ``state_dict`` (as extra state), so a policy's weights, a
checkpoint and a broadcast to rollout workers all carry the same normaliser.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn


class RunningMeanStd:
    """Mean and (population) variance of a stream of samples of shape ``shape``.

    ``update(x)`` takes a batch ``[B, *shape]``; ``merge(other)`` folds in statistics gathered elsewhere.
    Before any data, mean is 0 and var is 1 (normalisation is then the identity, up to clipping).
    """

    def __init__(self, shape: tuple[int, ...] | int, clip: float = 5.0, eps: float = 1e-8):
        self.shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.clip = float(clip)
        self.eps = float(eps)
        self.count = 0.0
        self.mean = np.zeros(self.shape, np.float64)
        self._m2 = np.zeros(self.shape, np.float64)  # sum of squared deviations from the mean

    @property
    def var(self) -> np.ndarray:
        """Population variance (1 where no data has been seen)."""
        if self.count <= 0:
            return np.ones(self.shape, np.float64)
        return self._m2 / self.count

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self.var + self.eps)

    def update(self, x: np.ndarray) -> None:
        """Fold in a batch ``x`` of shape ``[B, *shape]`` (any float dtype; computed in float64)."""
        x = np.asarray(x, np.float64).reshape((-1, *self.shape))
        if x.shape[0] == 0:
            return
        n = float(x.shape[0])
        mean = x.mean(axis=0)
        m2 = ((x - mean) ** 2).sum(axis=0)
        self._combine(n, mean, m2)

    def merge(self, other: RunningMeanStd) -> None:
        """Fold in another accumulator's statistics (e.g. from a rollout worker)."""
        if other.shape != self.shape:
            raise ValueError(f"cannot merge statistics of shape {other.shape} into {self.shape}")
        if other.count > 0:
            self._combine(other.count, other.mean, other._m2)

    def _combine(self, n_b: float, mean_b: np.ndarray, m2_b: np.ndarray) -> None:
        n_a = self.count
        n = n_a + n_b
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n_b / n)
        self._m2 = self._m2 + m2_b + delta**2 * (n_a * n_b / n)
        self.count = n

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """``clip((x - mean) / std)`` as float32, for numpy inputs of shape ``[..., *shape]``."""
        z = (np.asarray(x, np.float64) - self.mean) / self.std
        return np.clip(z, -self.clip, self.clip).astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        return {
            "count": self.count,
            "mean": self.mean.copy(),
            "m2": self._m2.copy(),
            "clip": self.clip,
            "eps": self.eps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        mean = np.asarray(state["mean"], np.float64)
        if mean.shape != self.shape:
            raise ValueError(f"normalizer state has shape {mean.shape}, expected {self.shape}")
        self.count = float(state["count"])
        self.mean = mean.copy()
        self._m2 = np.asarray(state["m2"], np.float64).copy()
        self.clip = float(state.get("clip", self.clip))
        self.eps = float(state.get("eps", self.eps))


class ObsNormalizer(nn.Module):
    """A torch module applying a :class:`RunningMeanStd` to float32 tensors ``[..., dim]``.

    ``update`` changes the statistics (call it in the trainer, never inside a rollout); ``forward`` only reads
    them. ``enabled=False`` makes it the identity (still loadable from / savable to checkpoints).
    """

    def __init__(self, dim: int, clip: float = 5.0, enabled: bool = True):
        super().__init__()
        self.rms = RunningMeanStd((dim,), clip=clip)
        self.enabled = enabled
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("inv_std", torch.ones(dim))

    def _sync(self) -> None:
        self.mean.copy_(torch.from_numpy(self.rms.mean.astype(np.float32)))
        self.inv_std.copy_(torch.from_numpy((1.0 / self.rms.std).astype(np.float32)))

    def update(self, x: np.ndarray | torch.Tensor) -> None:
        """Fold a raw observation batch ``[B, dim]`` into the statistics."""
        if not self.enabled:
            return
        if isinstance(x, torch.Tensor):
            x = x.detach().cpu().numpy()
        self.rms.update(x)
        self._sync()

    def merge(self, other: RunningMeanStd) -> None:
        if not self.enabled:
            return
        self.rms.merge(other)
        self._sync()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        c = self.rms.clip
        return torch.clamp((x - self.mean) * self.inv_std, -c, c)

    # The float64 statistics travel inside state_dict() under "<prefix>_extra_state".
    def get_extra_state(self) -> dict[str, Any]:
        return {"rms": self.rms.state_dict(), "enabled": self.enabled}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        self.rms.load_state_dict(state["rms"])
        self.enabled = bool(state.get("enabled", self.enabled))
        self._sync()
