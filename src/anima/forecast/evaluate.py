"""Evaluation of a forecaster on a dataset's test windows: APD, ADE, FDE, MMADE, MMFDE at K samples.

Metric conventions are those of :mod:`anima.metrics.forecast` (PROTOCOLS.md). The multimodal ground truth of
window ``i`` is the futures of every test window whose last observed pose lies within 0.5 m (L2 over the
pose vector) of window ``i``'s, itself included.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from anima.forecast.data import MotionData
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


def evaluate(fc: Forecaster, data: MotionData, k: int = 50, seed: int = 0) -> EvalResult:
    """Score ``fc`` on ``data.test_windows`` with ``k`` samples per window."""
    if fc.spec.pose_dim != data.spec.pose_dim or fc.spec.t_his != data.spec.t_his:
        raise ValueError(f"checkpoint is for {fc.spec.name} windows, data is {data.spec.name}")
    t_his = data.spec.t_his
    past, future = data.test_windows[:, :t_his], data.test_windows[:, t_his:]
    preds, seconds = predict_windows(fc, past, k, seed)
    mm = multimodal_indices(past[:, -1], MULTIMODAL_THRESHOLD)
    return EvalResult(forecast_metrics(preds, future, mm), len(past), k, seconds)


def zero_velocity_metrics(data: MotionData) -> dict[str, float]:
    """The zero-velocity reference (last observed pose held for the whole future), K = 1."""
    t_his, t_pred = data.spec.t_his, data.spec.t_pred
    past, future = data.test_windows[:, :t_his], data.test_windows[:, t_his:]
    preds = np.repeat(past[:, -1:], t_pred, axis=1)[:, None]
    return forecast_metrics(preds, future, multimodal_indices(past[:, -1], MULTIMODAL_THRESHOLD))
