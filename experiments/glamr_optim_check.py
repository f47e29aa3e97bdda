"""Can the global optimization correct a wrong trajectory, and with which camera prior? VALIDATION clips only.

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/glamr_optim_check.py runs/glamr/data/train \
        [--run RUN] [--predictor truth|perturbed|network] [--grid order=1,2 w_smooth=1,10 ...]

The trajectory predictor is replaced by a controlled one: ``truth`` (the ground-truth egocentric trajectory),
``perturbed`` (the truth with its steps scaled by 0.6 and a heading drift of 0.5 deg per frame: a plausible
undertrained predictor), or ``network`` (the trained ego predictor of ``--run``). The body is the CVAE
infiller's (prior mean). Prints one JSON line for the unoptimized trajectory and one per optimization setting
of the grid (G-MPJPE and accel over the validation windows, CPU seconds of the optimization).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time

import numpy as np
import torch

from anima.glamr.benchmark import load_split
from anima.glamr.config import OptimConfig
from anima.glamr.evaluate import score
from anima.glamr.geometry import global_to_ego
from anima.glamr.pipeline import (
    Models,
    Result,
    infill_samples,
    optimize_trajectories,
    predict_trajectory,
)
from anima.glamr.train import split_train_val
from anima.glamr.trajectory import to_world
from anima.motion.rotations import matrix_to_quat

STEP_SCALE, DRIFT_DEG = 0.6, 0.5


def controlled_ego(seq, kind: str, models: Models, angles: np.ndarray) -> torch.Tensor:
    """``[1, T, 11]`` egocentric trajectory of the chosen predictor (module docstring)."""
    if kind == "network":
        return predict_trajectory(models, angles, "ego", 0)
    ego = global_to_ego(seq["gt_root_pos"].astype(np.float64), seq["gt_root_quat"].astype(np.float64))
    ego[0, :2], ego[0, 9:] = 0.0, (1.0, 0.0)  # the predictor starts at the origin facing +X
    if kind == "perturbed":
        dphi = np.arctan2(ego[:, 10], ego[:, 9]) + np.deg2rad(DRIFT_DEG)
        ego[1:, :2] *= STEP_SCALE
        ego[1:, 9], ego[1:, 10] = np.cos(dphi[1:]), np.sin(dphi[1:])
    return torch.from_numpy(ego)[None]


def parse_grid(items: list[str]) -> list[dict[str, float]]:
    """``["cam_smooth_order=1,2", "w_smooth=1,10"]`` -> every combination as OptimConfig overrides."""
    keys, values = [], []
    for item in items:
        key, vals = item.split("=")
        field_type = {f.name: f.type for f in dataclasses.fields(OptimConfig)}[key]
        keys.append(key)
        values.append([int(v) if field_type == "int" else float(v) for v in vals.split(",")])
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("data", help="the training folder (its validation clips are used)")
    parser.add_argument("--run", default=None, help="run directory (default: the shipped models)")
    parser.add_argument("--predictor", choices=("truth", "perturbed", "network"), default="perturbed")
    parser.add_argument("--grid", nargs="*", default=["cam_smooth_order=1,2"], help="OptimConfig overrides")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seqs = split_train_val(load_split(args.data), 10)[1]
    models = Models.load(args.run)
    angles = [infill_samples(s, models, "infiller", 1, 0) for s in seqs]
    preds = [controlled_ego(s, args.predictor, models, a) for s, a in zip(seqs, angles, strict=True)]

    def report(setting: dict, results: list[Result], seconds: float) -> None:
        metrics = score(seqs, results, seconds).metrics
        print(json.dumps({"predictor": args.predictor, **setting, "g_mpjpe": round(metrics["g_mpjpe"], 1),
                          "accel": round(metrics["accel"], 1), "cpu_s": round(seconds, 1)}), flush=True)

    unoptimized = []
    for p, a in zip(preds, angles, strict=True):
        pos, rot = to_world(p.double(), "ego")
        unoptimized.append(Result(pos.numpy(), matrix_to_quat(rot.numpy()), a))
    report({"optimized": False}, unoptimized, 0.0)
    for setting in parse_grid(args.grid):
        start = time.process_time()
        results = optimize_trajectories(seqs, angles, preds, OptimConfig(**setting))
        report(setting, results, time.process_time() - start)


if __name__ == "__main__":
    main()
