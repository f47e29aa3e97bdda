"""Frames per CPU second of SimPoE's refinement unit when each frame is refined as it arrives (one torch
thread; ``anima.perceive.refine.streaming_fps`` on the shipped unit, synthetic poses and keypoints, so no
data is needed).

    python3 benchmarks/refine_streaming.py [--rounds 3]

Side by side against another commit's code (the way the figures in docs/results/perceive.md were made):

    git archive REV src | tar -x -C /tmp/old
    for i in 1 2; do PYTHONPATH=/tmp/old/src python3 benchmarks/refine_streaming.py --rounds 1
                     python3 benchmarks/refine_streaming.py --rounds 1; done
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from anima.perceive.models import SHIPPED_REFINER
from anima.perceive.refine import Evidence, load_refiner, refine_sequence, streaming_fps

FRAMES = 150


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    unit = load_refiner(SHIPPED_REFINER)
    rng = np.random.default_rng(0)
    dofs = unit.fk.skeleton.num_dofs
    root_pos = np.array([0.0, 0.0, 0.95]) + 0.01 * rng.standard_normal((FRAMES, 3))
    root_rot = np.tile(np.eye(3), (FRAMES, 1, 1))
    angles = 0.2 * rng.standard_normal((FRAMES, dofs))
    camera_rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # looking along +y, z up
    evidence = Evidence(0.1 * rng.standard_normal((FRAMES, 15, 2)), np.ones((FRAMES, 15)), camera_rot,
                        np.array([0.0, 1.0, 4.0]))
    limits = np.tile([-3.0, 3.0], (dofs, 1))
    for _ in range(args.rounds):
        print(f"streaming fps {streaming_fps(unit, root_pos, root_rot, angles, evidence, limits):.1f}", flush=True)
    refined = refine_sequence(unit, root_pos, root_rot, angles, evidence, limits)[1]
    print(f"checksum of the refined angles (equal across commits that compute the same): {refined.sum():.12f}")


if __name__ == "__main__":
    main()
