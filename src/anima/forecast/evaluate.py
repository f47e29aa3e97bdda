"""Evaluation of a forecaster on a dataset's windows: APD, ADE, FDE, MMADE, MMFDE at K samples.

Metric conventions are those of :mod:`anima.metrics.forecast` (PROTOCOLS.md). The multimodal ground truth of
window ``i`` is the futures of every window of the same split whose last observed pose lies within 0.5 m (L2
over the pose vector) of window ``i``'s, itself included. Also here: the checks that a sampler uses its
context (:func:`context_spread`) and that a CVAE uses its latent (:func:`posterior_usage`).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from anima.forecast.cvae import MotionCVAE
from anima.forecast.data import MotionData, split_windows
from anima.forecast.losses import gaussian_kl
from anima.forecast.models import Forecaster
from anima.metrics.forecast import forecast_metrics, multimodal_indices

MULTIMODAL_THRESHOLD = 0.5


@dataclasses.dataclass
class EvalResult:
    metrics: dict[str, float]
    """apd, ade, fde, mmade, mmfde (meters)."""
    windows: int
    k: int
    sample_seconds: float
    """Wall time to produce the K futures of every test window (decoding only, metrics excluded)."""


def shipped_checkpoint(dataset: str, model: str) -> Path:
    """The packaged checkpoint of ``model`` for ``dataset``; FileNotFoundError if none ships."""
    from anima.paths import PRETRAINED

    path = PRETRAINED / "forecast" / f"{dataset}_{model}.pt"
    if not path.is_file():
        raise FileNotFoundError(f"no shipped {dataset} {model} checkpoint ({path}); pass --run RUN")
    return path


def predict_windows(
    fc: Forecaster, past: np.ndarray, k: int, seed: int = 0, chunk: int = 32
) -> tuple[np.ndarray, float]:
    """``past [N, H, V]`` -> (``[N, K, T, V]`` futures, seconds spent sampling); one generator seeded once."""
    gen = torch.Generator().manual_seed(seed)
    out = []
    start = time.perf_counter()
    for i in range(0, len(past), chunk):
        out.append(fc.predict(past[i : i + chunk], k, gen).numpy())
    return np.concatenate(out), time.perf_counter() - start


def evaluate_windows(fc: Forecaster, windows: np.ndarray, k: int = 50, seed: int = 0) -> EvalResult:
    """Score ``fc`` on ``windows [N, t_total, V]`` with ``k`` samples per window."""
    t_his = fc.spec.t_his
    if windows.ndim != 3 or windows.shape[1:] != (fc.spec.t_total, fc.spec.pose_dim):
        raise ValueError(f"checkpoint is for {fc.spec.name} windows, got windows of shape {windows.shape}")
    past, future = windows[:, :t_his], windows[:, t_his:]
    preds, seconds = predict_windows(fc, past, k, seed)
    mm = multimodal_indices(past[:, -1], MULTIMODAL_THRESHOLD)
    return EvalResult(forecast_metrics(preds, future, mm), len(past), k, seconds)


def evaluate(fc: Forecaster, data: MotionData, k: int = 50, seed: int = 0, split: str = "test") -> EvalResult:
    """Score ``fc`` on the ``split`` ('test' or 'val') windows of ``data`` with ``k`` samples per window."""
    if fc.spec.pose_dim != data.spec.pose_dim or fc.spec.t_his != data.spec.t_his:
        raise ValueError(f"checkpoint is for {fc.spec.name} windows, data is {data.spec.name}")
    return evaluate_windows(fc, split_windows(data, split), k, seed)


@torch.no_grad()
def context_spread(fc: Forecaster, past: np.ndarray) -> dict[str, float]:
    """How much a DLow/DSF sampler's codes move with the context, against how much they differ across k.

    For DLow the offsets ``b_k(c)``, for DSF the codes ``z_k(c)``, over contexts ``past [B, H, V]``. Returns
    ``across_contexts`` (per map and latent dim, the std over the ``B`` contexts, averaged) and
    ``across_maps`` (per context and dim, the std over ``k``, averaged). A context-blind sampler has
    ``across_contexts`` ~ 0.
    """
    if fc.net is None:
        raise ValueError("context_spread applies to dsf/dlow checkpoints (the CVAE prior has no context)")
    past_t = torch.as_tensor(np.asarray(past, dtype=np.float32))
    codes = fc.net(past_t)[1] if fc.model == "dlow" else fc.net(past_t)
    return {
        "across_contexts": float(codes.std(dim=0).mean()),
        "across_maps": float(codes.std(dim=1).mean()),
    }


@torch.no_grad()
def posterior_usage(cvae: MotionCVAE, windows: np.ndarray, t_his: int) -> dict[str, float]:
    """How much a CVAE uses its latent on ``windows``: posterior KL (nats per window) and active dimensions.

    A dimension is active when the variance over windows of its posterior mean exceeds 0.01 (the usual
    "active units" count): the decoder can only read information from dimensions whose code varies.
    """
    x = torch.as_tensor(np.asarray(windows, dtype=np.float32))
    mu, logvar = cvae.posterior(cvae.encode_past(x[:, :t_his]), x[:, t_his:])
    return {
        "posterior_kl": float(gaussian_kl(mu, logvar).mean()),
        "active_dims": int((mu.var(dim=0) > 0.01).sum()),
    }


def zero_velocity_metrics(data: MotionData) -> dict[str, float]:
    """The zero-velocity reference (last observed pose held for the whole future), K = 1."""
    t_his, t_pred = data.spec.t_his, data.spec.t_pred
    past, future = data.test_windows[:, :t_his], data.test_windows[:, t_his:]
    preds = np.repeat(past[:, -1:], t_pred, axis=1)[:, None]
    return forecast_metrics(preds, future, multimodal_indices(past[:, -1], MULTIMODAL_THRESHOLD))
