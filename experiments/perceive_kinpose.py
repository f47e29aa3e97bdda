"""Train, ship and evaluate KinPose (the kinematic baseline of ``anima perceive``), as in docs/results/perceive.md.

    nice -n 19 python3 experiments/perceive_kinpose.py --out /work/runs/perceive/kinpose --minutes 4

Trains (or, with an existing run, resumes) in ``--out``, exports the validation-picked weights to the shipped
model, then evaluates it on HumanEva-I Validate with clean and noisy input and writes ``RUN/eval_*.json``.
Every step is an ``anima`` command, single-threaded; each is printed before it runs. ``--report`` prints the
markdown tables of docs/results/perceive.md from ``RUN/eval_*.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

TRAIN_FLAGS = ("--channels", "64", "--steps-per-round", "100", "--lr-decay", "0.97")


def anima(*args: str, stdout=None) -> None:
    cmd = ["nice", "-n", "19", "anima", *args]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=stdout, env={**os.environ, "OMP_NUM_THREADS": "1"})


def report(run: Path) -> None:
    metrics = ("mpjpe", "pa_mpjpe", "accel", "fs", "gp")
    for variant in ("clean", "noisy"):
        res = json.loads((run / f"eval_{variant}.json").read_text())
        print(f"\n| {variant} input | MPJPE | PA-MPJPE | Accel | FS | GP |\n|---|---|---|---|---|---|")
        rows = {"**Walk + Jog + Box**": res, **res["per_action"],
                **{n: r for n, r in res["every_action"].items() if n in ("Gestures", "ThrowCatch")},
                "all actions": res["all_actions"]}
        for name, row in rows.items():
            cells = " | ".join(f"{row[m]:.1f}" for m in metrics)
            print(f"| {name} | {cells} |")
        print(f"(ground truth fs/gp {res['gt_fs']:.1f}/{res['gt_gp']:.1f} on the protocol actions, "
              f"{res['all_actions']['gt_fs']:.1f}/{res['all_actions']['gt_gp']:.1f} on all; fps {res['fps']:.0f})")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="run directory")
    parser.add_argument("--minutes", default="4", help="training CPU minutes (total, a resumed run included)")
    parser.add_argument("--skip-train", action="store_true", help="export and evaluate the run as it is")
    parser.add_argument("--report", action="store_true", help="print the tables of RUN/eval_*.json")
    args = parser.parse_args()
    if args.report:
        report(args.out)
        return 0
    if not args.skip_train:
        resume = ("--resume",) if (args.out / "checkpoint.pt").is_file() else ()
        anima("perceive", "train", "--dataset", "humaneva", "--model", "kinematic", "--minutes", args.minutes,
              "--out", str(args.out), *TRAIN_FLAGS, *resume)
    anima("perceive", "export", str(args.out))
    for variant in ("clean", "noisy"):
        with open(args.out / f"eval_{variant}.json", "w") as f:
            anima("perceive", "eval", "--dataset", "humaneva", "--model", "kinematic", "--input", variant, "--json",
                  stdout=f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
