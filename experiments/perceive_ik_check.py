"""How much the IK onto cmu08 costs on its own: the ground truth of the validation carve (HumanEva ``Train``
tails, never ``Validate``) at 30 Hz through ``anima.perceive.ik``, scored against itself.

    nice -n 19 python3 experiments/perceive_ik_check.py

Prints the MPJPE / PA-MPJPE (mm) of the IK motion's 15 points (cmu08 proportions), of the same with each
bone given the ground truth's own median length (``anima.perceive.tracked.with_bone_lengths``), the mean
distance of the IK's points to its targets (the bone-length-corrected input), and the IK's CPU time per frame.
"""

import time

import numpy as np

from anima.humanoid import load_preset
from anima.metrics import pose
from anima.perceive.humaneva import JOINTS, load_humaneva
from anima.perceive.ik import HumanEvaIK, set_bone_lengths
from anima.perceive.tracked import with_bone_lengths


def main() -> None:
    ik = HumanEvaIK(load_preset("cmu08"))
    rows, per_joint, frames, cpu = [], [], 0, 0.0
    for take in load_humaneva().val:
        gt = take.joints[::2]  # 60 -> 30 Hz
        start = time.process_time()
        points = ik.points_at(*ik.solve(gt))
        cpu += time.process_time() - start
        frames += len(gt)
        fitted = with_bone_lengths(points, gt)
        fit = np.linalg.norm(points - set_bone_lengths(gt, ik.bone_lengths), axis=-1)
        rows.append((len(gt), pose.mpjpe_mm(points, gt), pose.pa_mpjpe_mm(points, gt), pose.mpjpe_mm(fitted, gt),
                     pose.pa_mpjpe_mm(fitted, gt), 1000 * fit.mean()))
        per_joint.append(len(gt) * 1000 * np.linalg.norm((fitted - fitted[:, :1]) - (gt - gt[:, :1]), axis=-1).mean(0))
    w = np.array([r[0] for r in rows], float)
    mean = lambda k: float(np.average([r[k] for r in rows], weights=w))  # noqa: E731
    print(f"validation carve, {len(rows)} takes, {frames} frames at 30 Hz")
    print(f"IK points (cmu08 proportions): MPJPE {mean(1):.1f}, PA-MPJPE {mean(2):.1f} mm")
    print(f"with the ground truth's bone lengths: MPJPE {mean(3):.1f}, PA-MPJPE {mean(4):.1f} mm")
    print(f"IK points to their targets: {mean(5):.1f} mm; {1000 * cpu / frames:.2f} CPU ms per frame")
    joint = np.sum(per_joint, axis=0) / w.sum()
    pairs = zip(JOINTS, joint, strict=True)
    print("per joint, with the bone lengths (mm): " + ", ".join(f"{n} {v:.0f}" for n, v in pairs))


if __name__ == "__main__":
    main()
