"""``anima glamr eval``: the metrics of digest §6.4 for one method over a folder of sequences.

Each sequence is run whole, then cut into 10 s windows (consecutive, aligned at their start; a last piece of
at least 1 s is kept, and a sequence shorter than that is one window). Per window:
- ``g_mpjpe``: G-MPJPE of sample 0 after aligning its first frame's root heading and xy with the ground truth;
- ``pa_mpjpe_visible``: PA-MPJPE of sample 0 on the visible frames;
- ``pa_mpjpe_occluded``: the best over the ``N`` samples of the PA-MPJPE on the hidden frames;
- ``accel``: acceleration error of sample 0 (pelvis-centred), all frames.
The reported value of each is the mean over the windows that have such frames. All in mm (accel mm/frame^2).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from anima.glamr.benchmark import Sequence
from anima.glamr.config import OptimConfig
from anima.glamr.pipeline import Models, Result, run_methods
from anima.metrics.glamr import (
    accel_error_mm,
    best_of_samples_mm,
    g_mpjpe_mm,
    pa_mpjpe_frames_mm,
    window_starts,
)

WINDOW_SECONDS = 10.0
MIN_WINDOW_SECONDS = 1.0


@dataclasses.dataclass
class Evaluation:
    metrics: dict[str, float]
    windows: int
    frames: int
    seconds: float
    per_sequence: dict[str, dict[str, float]]


def window_metrics(seq: Sequence, joints: np.ndarray, quats: np.ndarray, start: int, stop: int) -> dict[str, float]:
    """Metrics of one window; ``joints [N, T, 17, 3]`` world joints of the samples, ``quats [N, T, 4]`` roots."""
    sl = slice(start, stop)
    gt, gt_q = seq["gt_joints"][sl].astype(np.float64), seq["gt_root_quat"][sl].astype(np.float64)
    vis = seq["visible"][sl]
    pa = np.stack([pa_mpjpe_frames_mm(j[sl], gt) for j in joints])
    return {
        "g_mpjpe": g_mpjpe_mm(joints[0, sl], quats[0, sl], gt, gt_q),
        "pa_mpjpe_visible": float(pa[0, vis].mean()) if vis.any() else float("nan"),
        "pa_mpjpe_occluded": best_of_samples_mm(pa, ~vis),
        "accel": accel_error_mm(joints[0, sl], gt),
    }


def evaluate(seqs: list[Sequence], method: str, models: Models | None, samples: int = 1, seed: int = 0,
             optim: OptimConfig | None = None, progress: bool = False) -> Evaluation:
    """Run ``method`` on every sequence and average the window metrics (module docstring)."""
    start_time = time.perf_counter()
    results = run_methods(seqs, method, models, samples=samples, seed=seed, optim=optim, progress=progress)
    return score(seqs, results, time.perf_counter() - start_time)


def score(seqs: list[Sequence], results: list[Result], seconds: float) -> Evaluation:
    """The window metrics of world motion samples, one :class:`Result` per sequence (module docstring)."""
    rows: list[dict[str, float]] = []
    per_seq = {}
    for seq, res in zip(seqs, results, strict=True):
        joints = np.stack([seq.eval_joints(p, q, a) for p, q, a in zip(res.root_pos, res.root_quat, res.angles,
                                                                         strict=True)])
        wins = window_starts(seq.num_frames, round(WINDOW_SECONDS * seq.fps), round(MIN_WINDOW_SECONDS * seq.fps))
        seq_rows = [window_metrics(seq, joints, res.root_quat, a, b) for a, b in wins]
        rows.extend(seq_rows)
        per_seq[seq.name] = {k: float(np.nanmean([r[k] for r in seq_rows])) for k in seq_rows[0]}
    metrics = {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}
    frames = sum(s.num_frames for s in seqs)
    return Evaluation(metrics, len(rows), frames, seconds, per_seq)
