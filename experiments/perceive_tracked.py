"""Evaluate ``--model tracked`` on HumanEva-I and print the tables of docs/results/perceive.md (part 2).

    nice -n 19 python3 experiments/perceive_tracked.py --out /work/runs/perceive/tracked            # evaluate
    nice -n 19 python3 experiments/perceive_tracked.py --out /work/runs/perceive/tracked --sweep    # smoothing
    nice -n 19 python3 experiments/perceive_tracked.py --out /work/runs/perceive/tracked --report   # tables

Each evaluation is one ``anima perceive eval --model tracked ... --json`` (single-threaded, niced) written to
``OUT/<split>_<input>[_<ablation>].json``; ``--report`` reads them and prints markdown tables (all rows at the
tracker's 30 Hz, MPJPE/PA-MPJPE/FS/GP in mm, Accel in mm/frame^2 at 30 Hz). ``--sweep`` evaluates each
smoothing of :data:`SMOOTHING_GRID` on the validation carve (noisy input) and prints the one of lowest
tracked MPJPE: the default of ``--smoothing`` (``anima.perceive.config.TRACKED_SMOOTHING_S``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

RUNS = {  # name -> (split, input, extra flags)
    "test_noisy": ("test", "noisy", ()), "test_clean": ("test", "clean", ()),
    "test_noisy_no_residual": ("test", "noisy", ("--no-residual",)),
    "test_noisy_no_angle_residuals": ("test", "noisy", ("--no-angle-residuals",)),
    "val_noisy": ("val", "noisy", ()),
    "test_noisy_smoothing0": ("test", "noisy", ("--smoothing", "0")),
    "test_clean_smoothing0": ("test", "clean", ("--smoothing", "0")),
}  # fmt: skip
SMOOTHING_GRID = (0.0, 0.033, 0.067, 0.1)  # s: 0 to 3 frames at 30 Hz
ROW_NAMES = {"kinematic": "KinPose (kinematic)", "smoothed": "KinPose smoothed (the tracker's input)",
             "reference": "KinPose smoothed + IK (cmu08, not simulated)",
             "tracked": "KinPose + universal tracker", "tracked_bones": "... with the estimate's bone lengths"}
METRICS = ("mpjpe", "pa_mpjpe", "accel", "fs", "gp")


def evaluate(out: Path, names: list[str]) -> None:
    for name in names:
        split, variant, flags = RUNS[name]
        cmd = ["nice", "-n", "19", "anima", "perceive", "eval", "--dataset", "humaneva", "--model", "tracked",
               "--input", variant, "--split", split, *flags, "--json"]
        print("+", " ".join(cmd), flush=True)
        result = subprocess.run(cmd, check=True, capture_output=True, text=True,
                                env={**os.environ, "OMP_NUM_THREADS": "1"})
        (out / f"{name}.json").write_text(result.stdout)


def sweep(out: Path) -> None:
    scores = {}
    for sigma in SMOOTHING_GRID:
        name = f"val_noisy_smoothing{sigma:g}"
        path = out / f"{name}.json"
        if not path.is_file() or not path.stat().st_size:
            RUNS[name] = ("val", "noisy", ("--smoothing", str(sigma)))
            evaluate(out, [name])
        res = json.loads(path.read_text())
        scores[sigma] = res["mpjpe"]
        print(f"smoothing {sigma:g} s: " + ", ".join(f"{m} {res[m]:.1f}" for m in METRICS)
              + f", resets {res['resets']} ({res['resets_per_minute']:.1f}/min), kinematic mpjpe "
              f"{res['rows']['kinematic']['mpjpe']:.1f}", flush=True)
    print(f"picked: smoothing {min(scores, key=scores.get):g} s (lowest tracked MPJPE on the validation carve)")


def _line(label: str, row: dict) -> str:
    return f"| {label} | " + " | ".join(f"{row[m]:.1f}" for m in METRICS) + " |"


def report(out: Path) -> None:
    for name in RUNS:
        path = out / f"{name}.json"
        if not path.is_file() or not path.stat().st_size:
            continue
        res = json.loads(path.read_text())
        print(f"\n### {name}: {res['sequences']} sequences, {res['frames']} frames at {res['rate_hz']:g} Hz, "
              f"{res['resets']} resets ({res['resets_per_minute']:.1f}/min), residual force "
              f"{res['residual_force_n']:.0f} N, fps {res['fps']:.0f} (policy + simulation), "
              f"{res['fps_pipeline']:.0f} (pipeline)\n")
        print("| Walk + Jog + Box | " + " | ".join(METRICS) + " |\n|---|" + "---|" * len(METRICS))
        for row, label in ROW_NAMES.items():
            if row in res["rows"]:
                print(_line(label, res["rows"][row]))
        print(f"(ground truth's own joint-based FS / GP: {res['gt_fs']:.1f} / {res['gt_gp']:.1f})\n")
        print("| per action: tracked (kinematic) | " + " | ".join(METRICS) + " |\n|---|" + "---|" * len(METRICS))
        tracked, kin = res["rows"]["tracked"], res["rows"]["kinematic"]
        for action in [*tracked["per_action"], "all actions"]:
            t = tracked["all_actions"] if action == "all actions" else tracked["per_action"][action]
            k = kin["all_actions"] if action == "all actions" else kin["per_action"][action]
            print(f"| {action} | " + " | ".join(f"{t[m]:.1f} ({k[m]:.1f})" for m in METRICS) + " |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--report", action="store_true", help="print the tables of the evaluations in --out")
    parser.add_argument("--sweep", action="store_true", help="the smoothing sweep on the validation carve")
    parser.add_argument("--only", nargs="*", choices=list(RUNS), default=list(RUNS), help="evaluations to run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report:
        report(args.out)
    elif args.sweep:
        sweep(args.out)
    else:
        evaluate(args.out, args.only)
    return 0


if __name__ == "__main__":
    sys.exit(main())
