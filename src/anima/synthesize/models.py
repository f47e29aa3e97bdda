"""The kinematic policy kappa and the two deterministic baselines, behind one predictor interface.

Every model works on standardized feature windows (:mod:`.data`) and exposes

- ``loss(window [B, PAST + FUTURE, V], cfg) -> (scalar, {term: float})``: its training objective;
- ``forecast(past [B, PAST, V], k, generator) -> [B, K, FUTURE, V]``: ``K`` futures (identical copies for the
  deterministic baselines).

Models:

- ``kappa``: the motion CVAE of :mod:`anima.forecast.cvae` (GRU encoders, GRU decoder, ``z ~ N(0, I)``
  per segment), trained with its negative ELBO (:func:`anima.forecast.losses.cvae_loss`).
- ``erd``: Encoder-Recurrent-Decoder (Fragkiadaki et al. 2015): MLP encoder, LSTM, MLP decoder that
  predicts the next frame; trained with teacher forcing (ground-truth inputs, optionally with Gaussian
  noise of std ``erd_noise`` as in the paper) over the whole window, rolled out on its own outputs at test
  time.
- ``aclstm``: auto-conditioned LSTM (Li et al. 2018): a stacked LSTM predicting the next frame, trained
  on inputs that alternate ``ac_truth`` ground-truth frames and ``ac_self`` of its own outputs, so it
  learns to continue from its own errors; rolled out on its own outputs at test time.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch
from torch import nn

from anima.forecast.cvae import CVAEArch, MotionCVAE
from anima.forecast.losses import cvae_loss
from anima.synthesize.data import FUTURE, PAST

MODELS = ("kappa", "erd", "aclstm")
STOCHASTIC = {"kappa": True, "erd": False, "aclstm": False}


@dataclasses.dataclass(frozen=True)
class RecurrentArch:
    """Sizes of the deterministic baselines (saved in checkpoints)."""

    dim: int
    """V, the feature size."""
    hidden: int
    """LSTM hidden size (and the ERD encoder/decoder width)."""
    layers: int
    """Stacked LSTM layers."""


def _split(window: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    return window[:, :PAST], window[:, PAST:]


def _repeat(future: torch.Tensor, k: int) -> torch.Tensor:
    return future[:, None].expand(-1, k, -1, -1)


class Kappa(nn.Module):
    """The kinematic policy: :class:`MotionCVAE` over feature windows."""

    def __init__(self, arch: CVAEArch):
        super().__init__()
        self.arch = arch
        self.cvae = MotionCVAE(arch)

    def loss(self, window: torch.Tensor, cfg: Any) -> tuple[torch.Tensor, dict[str, float]]:
        past, future = _split(window)
        recon, mu, logvar = self.cvae(past, future)
        return cvae_loss(recon, future, past[:, -1], mu, logvar, cfg.beta_vae, cfg.lambda_v)

    def forecast(self, past: torch.Tensor, k: int, generator: torch.Generator | None = None) -> torch.Tensor:
        return self.cvae.sample(past, k, FUTURE, generator)

    def decode(self, past: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Futures ``[B, K, FUTURE, V]`` for given latents ``z [B, K, n_z]`` (the synthesis loop draws its own)."""
        return self.cvae.decode_many(past, z, FUTURE)


class NextFramePredictor(nn.Module):
    """Shared rollout of the baselines: ``step(x_t, state) -> (x_{t+1} prediction, state)``."""

    arch: RecurrentArch

    def step(self, x: torch.Tensor, state: Any) -> tuple[torch.Tensor, Any]:
        raise NotImplementedError

    def initial_state(self, batch: int, like: torch.Tensor) -> Any:
        h = torch.zeros(self.arch.layers, batch, self.arch.hidden, dtype=like.dtype, device=like.device)
        return h, h.clone()

    @torch.no_grad()
    def forecast(self, past: torch.Tensor, k: int, generator: torch.Generator | None = None) -> torch.Tensor:
        state = self.initial_state(past.shape[0], past)
        for t in range(PAST):  # read the observed frames; the last step predicts the first future frame
            pred, state = self.step(past[:, t], state)
        out = [pred]
        for _ in range(FUTURE - 1):
            pred, state = self.step(pred, state)
            out.append(pred)
        return _repeat(torch.stack(out, dim=1), k)


class ERD(NextFramePredictor):
    """Encoder (MLP) - recurrent (LSTM) - decoder (MLP), teacher-forced next-frame regression."""

    def __init__(self, arch: RecurrentArch):
        super().__init__()
        self.arch = arch
        h = arch.hidden
        self.encoder = nn.Sequential(nn.Linear(arch.dim, h), nn.ReLU(), nn.Linear(h, h))
        self.lstm = nn.LSTM(h, h, num_layers=arch.layers, batch_first=True)
        self.decoder = nn.Sequential(nn.Linear(h, h), nn.ReLU(), nn.Linear(h, arch.dim))

    def step(self, x: torch.Tensor, state: Any) -> tuple[torch.Tensor, Any]:
        out, state = self.lstm(self.encoder(x)[:, None], state)
        return self.decoder(out[:, 0]), state

    def loss(self, window: torch.Tensor, cfg: Any) -> tuple[torch.Tensor, dict[str, float]]:
        inputs = window[:, :-1]
        if cfg.erd_noise > 0:  # the ERD paper's remedy for feeding its own (imperfect) outputs at test time
            inputs = inputs + cfg.erd_noise * torch.randn_like(inputs)
        out, _ = self.lstm(self.encoder(inputs))
        err = (self.decoder(out) - window[:, 1:]).pow(2).mean()
        return err, {"mse": err.item()}


class ACLSTM(NextFramePredictor):
    """Stacked LSTM with a linear read-out, trained auto-conditioned (alternating truth / own outputs)."""

    def __init__(self, arch: RecurrentArch):
        super().__init__()
        self.arch = arch
        self.lstm = nn.LSTM(arch.dim, arch.hidden, num_layers=arch.layers, batch_first=True)
        self.readout = nn.Linear(arch.hidden, arch.dim)

    def step(self, x: torch.Tensor, state: Any) -> tuple[torch.Tensor, Any]:
        out, state = self.lstm(x[:, None], state)
        return self.readout(out[:, 0]), state

    def loss(self, window: torch.Tensor, cfg: Any) -> tuple[torch.Tensor, dict[str, float]]:
        state = self.initial_state(window.shape[0], window)
        period = cfg.ac_truth + cfg.ac_self
        preds, pred = [], window[:, 0]
        for t in range(window.shape[1] - 1):
            x = window[:, t] if t % period < cfg.ac_truth else pred
            pred, state = self.step(x, state)
            preds.append(pred)
        err = (torch.stack(preds, dim=1) - window[:, 1:]).pow(2).mean()
        return err, {"mse": err.item()}


def build_model(name: str, arch: dict[str, Any]) -> nn.Module:
    """A fresh model ``name`` from its arch fields (as saved in a checkpoint)."""
    if name == "kappa":
        return Kappa(CVAEArch(**{k: tuple(v) if isinstance(v, list) else v for k, v in arch.items()}))
    if name == "erd":
        return ERD(RecurrentArch(**arch))
    if name == "aclstm":
        return ACLSTM(RecurrentArch(**arch))
    raise ValueError(f"unknown model {name!r}; valid: {', '.join(MODELS)}")


def default_arch(name: str, dim: int, cfg: Any) -> dict[str, Any]:
    """The arch fields of model ``name`` for feature size ``dim`` from the training config."""
    if name == "kappa":
        return dataclasses.asdict(CVAEArch(dim, cfg.nz, cfg.hidden, mlp=(cfg.hidden,), dec_mlp=(cfg.hidden,)))
    layers = cfg.erd_layers if name == "erd" else cfg.aclstm_layers
    hidden = cfg.hidden if name == "erd" else cfg.aclstm_hidden
    return dataclasses.asdict(RecurrentArch(dim, hidden, layers))
