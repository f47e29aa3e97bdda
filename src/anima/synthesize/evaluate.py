"""Scoring predictors on a protocol's windows: MAE, FAE (10 samples averaged) and APD of the samples."""

from __future__ import annotations

import numpy as np
import torch

from anima.metrics.synthesis import synthesis_scores
from anima.synthesize.checkpoints import Predictor, joint_angles
from anima.synthesize.data import PAST

SAMPLES = 10
"""Samples per window for a stochastic method (digest 2.4); a deterministic one is scored on one."""


def score_windows(predictor: Predictor, windows: np.ndarray, samples: int = SAMPLES, seed: int = 0,
                  batch: int = 64) -> dict[str, float]:
    """``{"mae", "fae", "apd"}`` of ``predictor`` on raw-unit windows ``[N, PAST + FUTURE, V]``.

    The latents come from a generator seeded with ``seed`` (the caller's RNG is untouched), so a score is
    reproducible; the joint angles of the forecasts are compared with those of the true futures.
    """
    if len(windows) == 0:
        raise ValueError("no windows to score")
    k = samples if predictor.stochastic else 1
    generator = torch.Generator().manual_seed(seed)
    preds = np.concatenate([predictor.forecast(windows[i : i + batch, :PAST], k, generator)
                            for i in range(0, len(windows), batch)])
    return synthesis_scores(joint_angles(preds), joint_angles(windows[:, PAST:]))


def spread_subset(windows: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` windows spread evenly over ``windows`` (all of them when there are fewer)."""
    if len(windows) <= count:
        return windows
    return windows[np.linspace(0, len(windows) - 1, count).round().astype(int)]
