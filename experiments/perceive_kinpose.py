"""Train, ship and evaluate KinPose (the kinematic baseline of ``anima perceive``), as in docs/results/perceive.md.

    nice -n 19 python3 experiments/perceive_kinpose.py --out /work/runs/perceive/kinpose --minutes 4

Trains (or, with an existing run, resumes) in ``--out``, exports the validation-picked weights to the shipped
model, then evaluates it on HumanEva-I Validate with clean and noisy input and writes ``RUN/eval_*.json``.
Every step is an ``anima`` command, single-threaded; each is printed before it runs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

TRAIN_FLAGS = ("--channels", "64", "--steps-per-round", "100", "--lr-decay", "0.97")


def anima(*args: str, stdout=None) -> None:
    cmd = ["nice", "-n", "19", "anima", *args]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=stdout, env={**os.environ, "OMP_NUM_THREADS": "1"})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="run directory")
    parser.add_argument("--minutes", default="4", help="training CPU minutes (total, a resumed run included)")
    parser.add_argument("--skip-train", action="store_true", help="export and evaluate the run as it is")
    args = parser.parse_args()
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
