"""Where the GLAMR pipeline loses accuracy, on the VALIDATION clips only (never the test split).

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/glamr_diagnose.py runs/glamr/data/train [--run RUN]

Prints one JSON line per variant (G-MPJPE and accel over the validation windows, as ``anima glamr eval``):
- ``static``, ``glamr-noopt``: the methods of ``anima glamr eval``;
- ``oracle-trajectory``: the infilled body on the ground-truth world root path (the floor any trajectory
  method can reach with this infiller);
- ``noopt-gt-body``: the ego predictor run on the ground-truth hinge angles (is the infill the problem?);
and per-sequence speeds (m/s) and heading rates (deg/s) of the ground truth and of the predicted trajectory.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from anima.glamr.benchmark import load_split
from anima.glamr.evaluate import score
from anima.glamr.pipeline import Models, Result, infill_samples, predict_trajectory, run_methods
from anima.glamr.train import split_train_val
from anima.glamr.trajectory import to_world
from anima.motion.rotations import heading_angle, matrix_to_quat


def path_stats(pos: np.ndarray, quat: np.ndarray, fps: float) -> tuple[float, float]:
    """Mean horizontal speed (m/s) and mean absolute heading rate (deg/s) of a root path."""
    speed = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1).mean() * fps
    turn = np.abs(np.diff(np.unwrap(heading_angle(quat)))).mean() * fps
    return float(speed), float(np.rad2deg(turn))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("data", help="the training folder (its validation clips are used)")
    parser.add_argument("--run", default=None, help="run directory (default: the shipped models)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seqs = split_train_val(load_split(args.data), 10)[1]
    models = Models.load(args.run)

    def report(name: str, results: list[Result]) -> None:
        res = score(seqs, results, 0.0)
        print(json.dumps({"variant": name, **{k: round(v, 1) for k, v in res.metrics.items()}}), flush=True)

    for method in ("static", "glamr-noopt"):
        report(method, run_methods(seqs, method, models))
    noopt = run_methods(seqs, "glamr-noopt", models)
    angles = [infill_samples(s, models, "infiller", 1, 0) for s in seqs]
    report("oracle-trajectory", [Result(s["gt_root_pos"][None].astype(np.float64),
                                        s["gt_root_quat"][None].astype(np.float64), a)
                                 for s, a in zip(seqs, angles, strict=True)])
    gt_body = []
    for s in seqs:
        pos, rot = to_world(predict_trajectory(models, s["gt_angles"][None].astype(np.float64), "ego", 0).double(),
                            "ego")
        gt_body.append(Result(pos.numpy(), matrix_to_quat(rot.numpy()), s["gt_angles"][None].astype(np.float64)))
    report("noopt-gt-body", gt_body)
    for s, r in zip(seqs, noopt, strict=True):
        gt = path_stats(s["gt_root_pos"], s["gt_root_quat"], s.fps)
        pred = path_stats(r.root_pos[0], r.root_quat[0], s.fps)
        print(json.dumps({"sequence": s.name, "frames": s.num_frames, "camera": str(s["camera_kind"]),
                          "gt_speed": round(gt[0], 2), "pred_speed": round(pred[0], 2),
                          "gt_turn_deg_s": round(gt[1], 1), "pred_turn_deg_s": round(pred[1], 1)}), flush=True)


if __name__ == "__main__":
    main()
