"""Pick the hand-over of ``anima ego eval --method tracked`` on the validation takes (never the test split).

``python experiments/ego_tracked_select.py [TRAIN_DIR] [OUT.json]``: the validation takes are the ones PoseReg's
training held out of TRAIN_DIR (every 5th by name, :func:`anima.ego.posereg.split_train_val`). For each
(smooth, max_joint_error) of the grid, the tracker follows the shipped PoseReg's estimates of those takes with
no fail-safe (the fail-safe is calibrated afterwards, for the picked setting, at the thesis's kappa), and the
kinematic PoseReg estimate filtered the same way is scored too, so the physics is not credited with what the
filter alone does. The setting with the lowest validation E_pose is picked; OUT gets every row and the pick.
"""

from __future__ import annotations

import itertools
import json
import sys

import torch

from anima.atomic import atomic_write_text
from anima.ego.config import TrackedConfig
from anima.ego.dataset import load_folder
from anima.ego.posereg import evaluate, load_model, split_train_val
from anima.ego.tracked import Tracker, evaluate_tracked

SMOOTH = (0.0, 2.0, 4.0)
MAX_JOINT_ERROR = (0.5, 1.0)
KEYS = ("e_pose", "e_vel", "a_accl", "n_reset")


class CachedEstimator:
    """PoseReg with its states of each take computed once (the grid re-reads them for every setting)."""

    def __init__(self, est):
        self.net, self._est, self._cache = est.net, est, {}

    def states(self, flow):
        if id(flow) not in self._cache:
            self._cache[id(flow)] = self._est.states(flow)
        return self._cache[id(flow)]


def main(train_dir: str = "runs/ego/data/cross/train", out: str = "runs/ego/tracked/select.json") -> None:
    torch.set_num_threads(1)
    est = CachedEstimator(load_model(None))
    _, val = split_train_val(load_folder(train_dir), every=5)
    print(f"validation takes: {[s.name for s in val]} ({sum(s.num_frames for s in val)} frames)", flush=True)
    rows = []
    for sigma in SMOOTH:
        row = {"method": "posereg", "smooth": sigma, **evaluate(est, val, smooth=sigma)["metrics"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
    for sigma, max_error in itertools.product(SMOOTH, MAX_JOINT_ERROR):
        tracker = Tracker.load(TrackedConfig(smooth=sigma, max_joint_error=max_error))
        res = evaluate_tracked(est, tracker, val, threshold=None)
        row = {"method": "tracked", "smooth": sigma, "max_joint_error": max_error,
               **{k: res["metrics"][k] for k in KEYS}, "tracker": tracker.fingerprint}
        rows.append(row)
        print(json.dumps(row), flush=True)
    pick = min((r for r in rows if r["method"] == "tracked"), key=lambda r: r["e_pose"])
    atomic_write_text(out, json.dumps({"rows": rows, "pick": pick}, indent=1) + "\n")
    print(f"picked smooth {pick['smooth']}, max_joint_error {pick['max_joint_error']} "
          f"(validation E_pose {pick['e_pose']:.4f}) -> {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
