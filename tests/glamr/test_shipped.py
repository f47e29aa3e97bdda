"""The shipped GLAMR models load and run on a sequence made from the shipped walk."""

from __future__ import annotations

import numpy as np

from anima.glamr.config import OptimConfig
from anima.glamr.evaluate import evaluate
from anima.glamr.pipeline import Models


def test_shipped_models_run_the_pipeline(sequence):
    models = Models.load()
    assert set(models.nets) == {"infiller", "convae", "traj_ego", "traj_global"}
    assert len(models.stats.mean) == sequence["gt_angles"].shape[1]
    res = evaluate([sequence], "glamr", models, samples=2, optim=OptimConfig(iters_cam=5, iters_all=5))
    assert all(np.isfinite(v) for v in res.metrics.values())
