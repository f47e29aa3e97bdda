"""One HumanEva-I Validate sequence in the input format of ``anima perceive run`` (for local checks only: the
file holds HumanEva data, which is research-only; never commit it).

    nice -n 19 python3 experiments/perceive_take_to_npz.py "S2/Walking 1 chunk0" 1 --input noisy -o /tmp/walk.npz
    nice -n 19 anima perceive run /tmp/walk.npz -o /tmp/walk.mp4 --json

The run format has no lens distortion, so the keypoints are undistorted with the recovered camera
(``K [a, b, 1]`` of the normalized coordinates); ``perceive run --json`` then reproduces ``perceive eval``'s
numbers for that sequence.
"""

from __future__ import annotations

import argparse

import numpy as np

from anima.atomic import atomic_path
from anima.perceive import models
from anima.perceive.evaluate import input_keypoints
from anima.perceive.humaneva import FPS, load_humaneva
from anima.perceive.train import camera_of


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("take", help='"SUBJECT/TAKE" of the Validate partition, e.g. "S2/Walking 1 chunk0"')
    parser.add_argument("camera", type=int, choices=(1, 2, 3))
    parser.add_argument("--input", choices=("clean", "noisy"), default="clean")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args()
    subject, name = args.take.split("/", 1)
    take = next(t for t in load_humaneva().test if t.subject == subject and t.name == name)
    cam = camera_of(models.cameras(), take, args.camera - 1)
    kp, conf = input_keypoints(take, args.camera - 1, args.input)
    undistorted = cam.normalized(kp) @ cam.K[:2, :2].T + cam.K[:2, 2]
    undistorted[conf == 0] = 0.0  # a dropped joint stays where the detector wrote it
    with atomic_path(args.output) as tmp:
        np.savez(tmp, keypoints_2d=undistorted, confidence=conf, K=cam.K, R=cam.R, t=cam.t, fps=np.float64(FPS),
                 gt_3d=take.joints)
    print(f"wrote {args.output}: {take.key} C{args.camera}, {take.num_frames} frames, {args.input} input")


if __name__ == "__main__":
    main()
