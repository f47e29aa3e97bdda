"""Stage II, motion infilling: hinge angles on the frames the estimator missed (thesis ch. 6, digest §6.1).

A pose is the humanoid's hinge-angle vector (``Motion.angles``, ``[D]`` radians; the root is not infilled,
its path is in camera coordinates). Every infiller maps ``angles [T, D]`` (NaN rows where hidden) and
``visible [T]`` to a complete ``[T, D]``:

- :func:`linear_infill`: per-DoF linear interpolation between the nearest visible frames, held at the ends;
- :func:`last_pose_infill`: the last visible pose repeated (the first visible one before any);
- :class:`ConvAE`: a 1D convolutional autoencoder over masked windows (Kaufmann et al. 2020's idea);
- :class:`InfillerCVAE`: GLAMR's generative infiller, a CVAE transformer whose context encoder attends only to
  visible frames, with a time-based positional encoding, a learned prior and a decoder queried at every frame.

The learned models run on windows of ``h = h_c + h_o + h_l`` frames (10 / 30 / 10) slid by ``h_o``
(:func:`sliding_infill`): the first ``h_c`` frames are context (visible or already infilled), the middle
``h_o`` are filled, the last ``h_l`` are look-ahead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from anima.forecast.cvae import mlp


# --------------------------------------------------------------------------------------------- baselines
def linear_infill(angles: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Per-DoF linear interpolation across hidden frames (``np.interp`` holds the end values)."""
    if not visible.any():
        raise ValueError("no visible frame to infill from")
    t = np.arange(len(angles))
    known = np.flatnonzero(visible)
    return np.stack([np.interp(t, known, angles[known, d]) for d in range(angles.shape[1])], axis=1)


def last_pose_infill(angles: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Each hidden frame takes the last visible pose before it (the first visible pose if none is before)."""
    if not visible.any():
        raise ValueError("no visible frame to infill from")
    idx = np.where(visible, np.arange(len(angles)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = np.flatnonzero(visible)[0]
    return angles[idx]


# --------------------------------------------------------------------------------------------- windows
@dataclasses.dataclass(frozen=True)
class WindowSpec:
    """The sliding window (digest §6.1 [code]): context, infilled and look-ahead frames."""

    context: int = 10
    infill: int = 30
    lookahead: int = 10

    @property
    def length(self) -> int:
        return self.context + self.infill + self.lookahead


WindowFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``(angles [B, h, D] normalized with zeros where hidden, visible [B, h]) -> [B, h, D]`` predictions."""


def sliding_infill(angles: np.ndarray, visible: np.ndarray, spec: WindowSpec, predict: WindowFn) -> np.ndarray:
    """Autoregressive sliding-window infilling of ``angles [T, D]`` (normalized; values on hidden frames are
    ignored). Window ``k`` covers ``[k h_o, k h_o + h)`` and fills the hidden frames of
    ``[k h_o + h_c, (k + 1) h_o + h_c)`` (the first window also its context), so the filled parts tile the
    sequence and each window's context is already known. Frames past the end are hidden padding; windows
    with nothing to fill are skipped.
    """
    t, d = angles.shape
    out = np.where(visible[:, None], angles, 0.0).astype(np.float32)
    known = visible.copy()
    for start in range(0, t, spec.infill):
        fill = np.arange(start + spec.context if start else 0, min(start + spec.context + spec.infill, t))
        fill = fill[~known[fill]]
        if len(fill) == 0:
            continue
        stop = min(start + spec.length, t)
        win = np.zeros((1, spec.length, d), dtype=np.float32)
        win_known = np.zeros((1, spec.length), dtype=bool)
        win[0, : stop - start], win_known[0, : stop - start] = out[start:stop], known[start:stop]
        out[fill] = predict(win, win_known)[0, fill - start]
        known[fill] = True
    return out


def random_window_mask(rng: np.random.Generator, batch: int, spec: WindowSpec, hidden: tuple[int, int],
                       lookahead_drop: float = 0.3) -> np.ndarray:
    """Training visibility ``[B, h]``: ``U[hidden]`` consecutive hidden frames after the first ``h_c`` (thesis:
    the context is never touched); with probability ``lookahead_drop`` the look-ahead is hidden too."""
    mask = np.ones((batch, spec.length), dtype=bool)
    for b in range(batch):
        n = int(rng.integers(hidden[0], hidden[1] + 1))
        start = int(rng.integers(spec.context, spec.length - n + 1))
        mask[b, start : start + n] = False
        if rng.random() < lookahead_drop:
            mask[b, spec.context + spec.infill :] = False
    return mask


# --------------------------------------------------------------------------------------------- ConvAE
@dataclasses.dataclass(frozen=True)
class ConvAEArch:
    pose_dim: int
    channels: int = 128
    kernel: int = 5


class ConvAE(nn.Module):
    """Masked poses + mask channel ``[B, D + 1, h]`` -> conv encoder (two stride-2 layers) -> transposed-conv
    decoder -> poses ``[B, h, D]``."""

    def __init__(self, arch: ConvAEArch):
        super().__init__()
        self.arch = arch
        c, k, d = arch.channels, arch.kernel, arch.pose_dim
        pad = k // 2
        self.net = nn.Sequential(
            nn.Conv1d(d + 1, c, k, padding=pad), nn.ReLU(),
            nn.Conv1d(c, c, k, stride=2, padding=pad), nn.ReLU(),
            nn.Conv1d(c, c, k, stride=2, padding=pad), nn.ReLU(),
            nn.ConvTranspose1d(c, c, 4, stride=2, padding=1), nn.ReLU(),
            nn.ConvTranspose1d(c, c, 4, stride=2, padding=1), nn.ReLU(),
            nn.Conv1d(c, d, k, padding=pad),
        )

    def forward(self, poses: torch.Tensor, visible: torch.Tensor) -> torch.Tensor:
        h = poses.shape[1]
        x = torch.cat([poses * visible[..., None], visible[..., None].float()], dim=-1).transpose(1, 2)
        pad = (-h) % 4
        y = self.net(nn.functional.pad(x, (0, pad)))[..., :h]
        return y.transpose(1, 2)


# --------------------------------------------------------------------------------------------- CVAE
@dataclasses.dataclass(frozen=True)
class InfillerArch:
    """Sizes of :class:`InfillerCVAE` (digest [code] values in brackets; ours are smaller for a CPU budget)."""

    pose_dim: int
    d_model: int = 128  # [256]
    heads: int = 4  # [8]
    layers: int = 2
    ff: int = 256  # [512]
    nz: int = 32  # [128]
    dropout: float = 0.1
    out_mlp: tuple[int, ...] = (256,)  # [512, 256]
    residual: bool = False  # decode a correction of the window's linear interpolation (False: whole poses)


def time_encoding(frames: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal encoding evaluated at each frame's time index ``frames [..., L]`` -> ``[..., L, dim]``."""
    half = torch.arange(0, dim, 2, dtype=torch.float32, device=frames.device)
    freq = torch.exp(-math.log(10000.0) * half / dim)
    ang = frames[..., None].float() * freq
    return torch.stack([ang.sin(), ang.cos()], dim=-1).flatten(-2)


def linear_window(poses: torch.Tensor, visible: torch.Tensor) -> torch.Tensor:
    """:func:`linear_infill` of each window ``poses [B, h, D]``, ``visible [B, h]`` in torch (ends held; a
    window with no visible frame gives zeros, the mean pose in normalized units)."""
    b, h, _ = poses.shape
    t = torch.arange(h, device=poses.device).expand(b, h)
    prev = torch.where(visible, t, -1).cummax(1).values
    nxt = torch.where(visible, t, h).flip(1).cummin(1).values.flip(1)
    prev_ok, next_ok = prev >= 0, nxt < h
    lo = torch.where(prev_ok, prev, nxt).clamp(0, h - 1)
    hi = torch.where(next_ok, nxt, prev).clamp(0, h - 1)
    span = (hi - lo).clamp(min=1)
    w = ((t - lo) / span).clamp(0, 1)[..., None]
    pick = lambda idx: poses.gather(1, idx[..., None].expand(-1, -1, poses.shape[2]))  # noqa: E731
    out = (1 - w) * pick(lo) + w * pick(hi)
    return out * (prev_ok | next_ok)[..., None]


def masked_mean(x: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """Mean of ``x [B, L, C]`` over the positions where ``keep [B, L]`` is True."""
    w = keep.float()[..., None]
    return (x * w).sum(1) / w.sum(1).clamp(min=1.0)


class InfillerCVAE(nn.Module):
    """GLAMR's motion infiller (module docstring). Shapes: poses ``[B, h, D]`` (normalized), visible ``[B, h]``.

    - context encoder: a learned start token + the visible frames (time-encoded), a Transformer encoder whose
      attention masks hidden frames out (they are never padded in as values);
    - posterior ``q(z | context, full window)``: a Transformer encoder over the ground-truth window, mean-pooled
      with the pooled context, MLP -> ``(mu, logvar)``;
    - learned prior ``p(z | context)``: MLP on the pooled context -> ``(mu, logvar)``;
    - decoder: queries ``time_encoding(t) + W z`` for all ``h`` frames attend to the context memory
      (Transformer decoder), then an MLP -> poses, or with ``arch.residual`` a correction added to the window's
      linear interpolation (so an untrained decoder is already the linear baseline, not the mean pose).
    """

    def __init__(self, arch: InfillerArch):
        super().__init__()
        self.arch = arch
        d, nz = arch.d_model, arch.nz
        self.pose_in = nn.Linear(arch.pose_dim, d)
        self.start = nn.Parameter(torch.zeros(1, 1, d))

        def encoder(layers: int) -> nn.TransformerEncoder:
            layer = nn.TransformerEncoderLayer(d, arch.heads, arch.ff, arch.dropout, batch_first=True)
            return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)

        self.context_encoder = encoder(arch.layers)
        self.data_encoder = encoder(1)
        self.posterior_head = mlp((2 * d, d))
        self.posterior_out = nn.Linear(d, 2 * nz)
        self.prior_head = mlp((d, d))
        self.prior_out = nn.Linear(d, 2 * nz)
        self.z_in = nn.Linear(nz, d)
        dec_layer = nn.TransformerDecoderLayer(d, arch.heads, arch.ff, arch.dropout, batch_first=True)
        self.decoder = nn.TransformerDecoder(dec_layer, arch.layers)
        self.out = nn.Sequential(mlp((d, *arch.out_mlp), act=nn.ReLU), nn.Linear(arch.out_mlp[-1], arch.pose_dim))

    def _frames(self, b: int, h: int, device: torch.device) -> torch.Tensor:
        return torch.arange(h, device=device).expand(b, h)

    def encode_context(self, poses: torch.Tensor, visible: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Memory ``[B, 1 + h, d]`` and its key mask ``[B, 1 + h]`` (True = attend)."""
        b, h, _ = poses.shape
        tokens = self.pose_in(poses) + time_encoding(self._frames(b, h, poses.device), self.arch.d_model)
        tokens = torch.cat([self.start.expand(b, 1, -1), tokens], dim=1)
        keep = torch.cat([torch.ones(b, 1, dtype=torch.bool, device=poses.device), visible], dim=1)
        return self.context_encoder(tokens, src_key_padding_mask=~keep), keep

    def prior(self, memory: torch.Tensor, keep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, logvar = self.prior_out(self.prior_head(masked_mean(memory, keep))).chunk(2, dim=-1)
        return mu, logvar

    def posterior(self, memory: torch.Tensor, keep: torch.Tensor, target: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        b, h, _ = target.shape
        data = self.data_encoder(self.pose_in(target) + time_encoding(self._frames(b, h, target.device),
                                                                      self.arch.d_model))
        feat = torch.cat([masked_mean(memory, keep), data.mean(1)], dim=-1)
        mu, logvar = self.posterior_out(self.posterior_head(feat)).chunk(2, dim=-1)
        return mu, logvar

    def decode(self, memory: torch.Tensor, keep: torch.Tensor, z: torch.Tensor, h: int) -> torch.Tensor:
        b = memory.shape[0]
        queries = time_encoding(self._frames(b, h, memory.device), self.arch.d_model) + self.z_in(z)[:, None]
        return self.out(self.decoder(queries, memory, memory_key_padding_mask=~keep))

    def _poses(self, decoded: torch.Tensor, poses: torch.Tensor, visible: torch.Tensor) -> torch.Tensor:
        return decoded + linear_window(poses, visible) if self.arch.residual else decoded

    def forward(self, poses: torch.Tensor, visible: torch.Tensor, target: torch.Tensor
                ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]:
        """Reconstruction through the posterior: (poses ``[B, h, D]``, posterior (mu, logvar), prior (mu, logvar))."""
        memory, keep = self.encode_context(poses * visible[..., None], visible)
        post = self.posterior(memory, keep, target)
        prior = self.prior(memory, keep)
        z = post[0] + torch.randn_like(post[0]) * torch.exp(0.5 * post[1])
        return self._poses(self.decode(memory, keep, z, poses.shape[1]), poses, visible), post, prior

    @torch.no_grad()
    def sample(self, poses: torch.Tensor, visible: torch.Tensor, generator: torch.Generator | None = None,
               mean: bool = False) -> torch.Tensor:
        """Infilled windows ``[B, h, D]`` with ``z`` drawn from the learned prior (its mean when ``mean``)."""
        memory, keep = self.encode_context(poses * visible[..., None], visible)
        mu, logvar = self.prior(memory, keep)
        noise = torch.zeros_like(mu) if mean else torch.randn(mu.shape, generator=generator)
        return self._poses(self.decode(memory, keep, mu + noise * torch.exp(0.5 * logvar), poses.shape[1]), poses,
                           visible)


def gaussian_kl_between(mu_q: torch.Tensor, logvar_q: torch.Tensor, mu_p: torch.Tensor, logvar_p: torch.Tensor
                        ) -> torch.Tensor:
    """``KL(N(mu_q, diag e^logvar_q) || N(mu_p, diag e^logvar_p))`` per row ``[B, n_z] -> [B]`` (learned prior).

    ``0.5 * sum_d (logvar_p - logvar_q + (e^logvar_q + (mu_q - mu_p)^2) / e^logvar_p - 1)``. With ``mu_p = 0``,
    ``logvar_p = 0`` it equals :func:`anima.forecast.losses.gaussian_kl`.
    """
    return 0.5 * torch.sum(logvar_p - logvar_q + (logvar_q.exp() + (mu_q - mu_p).pow(2)) / logvar_p.exp() - 1, -1)
