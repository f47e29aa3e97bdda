"""How much of KinPose's error is the root placement? An oracle lifter (the true root-relative pose) with the
root placed from the camera geometry exactly as KinPose places it, on HumanEva-I Validate.

    nice -n 19 python3 experiments/perceive_oracle_root.py

Prints one JSON object per input variant (clean, noisy): the metrics of ``perceive eval`` (MPJPE, PA-MPJPE,
Accel are 0 by construction on clean input: only FS and GP, and the root error, carry information) and the
mean root position error (mm).
"""

from __future__ import annotations

import json

import numpy as np

from anima.perceive import models
from anima.perceive.evaluate import _mean, input_keypoints, sequence_metrics, sole_offset_m
from anima.perceive.humaneva import NUM_CAMERAS, load_humaneva
from anima.perceive.lifter import place_root
from anima.perceive.train import camera_of


def main() -> None:
    cameras, data = models.cameras(), load_humaneva()
    sole = sole_offset_m(data.all_train_takes())  # the value KinPose's training saved with the model
    for variant in ("clean", "noisy"):
        rows, root_errors = [], []
        for take in data.test:
            for c in range(NUM_CAMERAS):
                cam = camera_of(cameras, take, c)
                kp, conf = input_keypoints(take, c, variant)
                xc = cam.to_camera(take.joints)
                relative = xc - xc[:, :1]
                pred = cam.to_world(relative + place_root(relative, cam.normalized(kp), conf)[:, None])
                rows.append(sequence_metrics(pred, take.joints, sole))
                root_errors.append(np.linalg.norm(pred[:, 0] - take.joints[:, 0], axis=-1))
        print(json.dumps({"input": variant, "oracle": "root-relative pose", **_mean(rows),
                          "root_error_mm": float(1000.0 * np.concatenate(root_errors).mean())}))


if __name__ == "__main__":
    main()
