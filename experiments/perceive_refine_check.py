"""Does a refinement unit read the keypoints? Perturb a known pose, give the unit that pose's own exact
keypoints, and print the mean point error (mm) before and after refining (docs/results/perceive.md, part 3).

    nice -n 19 python3 experiments/perceive_refine_check.py runs/perceive/refine3/run runs/perceive/refine3mix/run

The poses: three frames of the shipped CMU walk (02_01) on ``cmu08``, 4 m in front of a camera like
HumanEva's (the one of ``tests/perceive/test_refine_train.py``); each unit its run's validation-picked weights.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from anima.glamr.geometry import look_at
from anima.humanoid import load_preset, retarget
from anima.motion import load_motion
from anima.motion.rotations import quat_to_matrix
from anima.paths import ASSETS
from anima.perceive.cameras import Camera
from anima.perceive.ik import HUMANOID, HumanEvaIK
from anima.perceive.models import refiner
from anima.perceive.refine import Evidence, refine_sequence

PERTURBATIONS = {  # name -> (hinge offsets (rad), root offset (m))
    "one knee and one elbow +0.3 rad": ({"ltibia_x": 0.3, "lradius_x": 0.3}, (0.0, 0.0, 0.0)),
    "root (+4, 0, -3) cm": ({}, (0.04, 0.0, -0.03)),
    "four hinges and the root": ({"ltibia_x": 0.3, "rfemur_x": -0.25, "lradius_x": 0.3, "rhumerus_z": 0.25},
                                 (0.04, 0.0, -0.03)),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="refinement-unit runs or checkpoints")
    args = parser.parse_args()
    torch.set_num_threads(1)
    skeleton = load_preset(HUMANOID)
    ik = HumanEvaIK(skeleton)
    walk = retarget(load_motion(ASSETS / "mocap" / "02_01.amc"), skeleton).resample(30.0).slice(0, 30)
    root_pos = walk.root_pos[::10] - walk.root_pos[::10].mean(0) + [0.3, 0.0, walk.root_pos[:, 2].mean()]
    root_rot, angles = quat_to_matrix(walk.root_quat[::10]), walk.angles[::10]
    rot, trans = look_at(np.array([[0.0, -4.0, 1.5]]), np.array([[0.3, 0.0, 1.0]]))
    camera = Camera(np.array([[760.0, 0.0, 300.0], [0.0, 758.0, 232.0], [0.0, 0.0, 1.0]]), rot[0], trans[0])
    truth = ik.points_at(root_pos, root_rot, angles)
    cam = camera.to_camera(truth)
    evidence = Evidence(cam[..., :2] / cam[..., 2:3], np.ones(truth.shape[:2]), camera.R, camera.t)
    for run in args.runs:
        unit = refiner(run)
        for name, (hinges, root) in PERTURBATIONS.items():
            perturbed = angles.copy()
            for dof, delta in hinges.items():
                perturbed[:, skeleton.dof_names.index(dof)] += delta
            moved = root_pos + np.array(root)
            before = np.linalg.norm(ik.points_at(moved, root_rot, perturbed) - truth, axis=-1).mean()
            pos, refined = refine_sequence(unit, moved, root_rot, perturbed, evidence, ik.limits)
            after = np.linalg.norm(ik.points_at(pos, root_rot, refined) - truth, axis=-1).mean()
            print(f"{run}: {name}: {1000 * before:.1f} -> {1000 * after:.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
