"""Where the tracked humanoid's error comes from, per body (``--body``), on the validation carve: the
simulated points against the reference the tracker followed (the refined IK pose), split into the pelvis
(the root's placement) and the root-relative pose, and against the ground truth the same way.

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/perceive_body_check.py cmu08 segments [--input noisy]
        [--body-limit L]

Prints one line per body, Walk + Jog + Box, mm, averaged over frames.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def split_error(pred: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """(MPJPE, pelvis error, root-relative MPJPE) in mm of ``pred`` against ``truth`` ``[T, 15, 3]``."""
    full = np.linalg.norm(pred - truth, axis=-1).mean()
    pelvis = np.linalg.norm(pred[:, 0] - truth[:, 0], axis=-1).mean()
    relative = np.linalg.norm((pred - pred[:, :1]) - (truth - truth[:, :1]), axis=-1).mean()
    return 1000 * full, 1000 * pelvis, 1000 * relative


def main() -> int:
    import torch

    from anima.perceive import models
    from anima.perceive.config import BODIES, BODY_LIMIT, REFINE_SMOOTHING_S, TRACKED_SMOOTHING_S
    from anima.perceive.evaluate import input_keypoints
    from anima.perceive.humaneva import FPS, NUM_CAMERAS, TABLE_ACTIONS, load_humaneva
    from anima.perceive.lifter import estimate_world
    from anima.perceive.refine import evidence_of
    from anima.perceive.run import resample
    from anima.perceive.tracked import load_tracked, track
    from anima.perceive.train import camera_of

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bodies", nargs="+", choices=BODIES)
    parser.add_argument("--input", choices=("clean", "noisy"), default="noisy")
    parser.add_argument("--body-limit", type=float, default=BODY_LIMIT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    kinpose, cameras = models.kinpose(), models.cameras()
    takes = [t for t in load_humaneva().split("val") if t.action in TABLE_ACTIONS.values()]
    print("| body | sim vs reference: MPJPE / pelvis / root-relative | sim vs truth: MPJPE / pelvis / root-relative "
          "| reference vs truth: MPJPE / pelvis / root-relative | resets |\n|---|---|---|---|---|")
    for body in args.bodies:
        tracker = load_tracked(smoothing_s=TRACKED_SMOOTHING_S, refiner=models.refiner(),
                               evidence_smoothing_s=REFINE_SMOOTHING_S, body=body, body_limit=args.body_limit)
        rows, weights, resets = [], [], 0
        for take in takes:
            for c in range(NUM_CAMERAS):
                kp, conf = input_keypoints(take, c, args.input)
                camera = camera_of(cameras, take, c)
                seq = track(tracker, estimate_world(kinpose.model, kp, conf, camera), FPS,
                            evidence=evidence_of(kp, conf, camera, FPS, tracker.fps))
                gt = resample(take.joints, FPS, tracker.fps)[0][: seq.num_frames]
                rows.append(split_error(seq.sim_joints, seq.refined_joints) + split_error(seq.sim_joints, gt)
                            + split_error(seq.refined_joints, gt))
                weights.append(seq.num_frames)
                resets += len(seq.resets)
        m = np.average(np.array(rows), axis=0, weights=weights)
        print(f"| {body} | {m[0]:.1f} / {m[1]:.1f} / {m[2]:.1f} | {m[3]:.1f} / {m[4]:.1f} / {m[5]:.1f} | "
              f"{m[6]:.1f} / {m[7]:.1f} / {m[8]:.1f} | {resets} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
