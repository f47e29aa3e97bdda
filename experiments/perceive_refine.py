"""Pretrain SimPoE's refinement unit, evaluate ``--model tracked --refine`` and print the tables of
docs/results/perceive.md (part 3).

    nice -n 19 python3 experiments/perceive_refine.py --out /work/runs/perceive/refine --train --minutes 10
    nice -n 19 python3 experiments/perceive_refine.py --out /work/runs/perceive/refine --val     # choices
    nice -n 19 python3 experiments/perceive_refine.py --out /work/runs/perceive/refine --test    # once
    nice -n 19 python3 experiments/perceive_refine.py --out /work/runs/perceive/refine --report

``--train`` runs (or resumes) ``anima perceive train-refine --out OUT/run``; every evaluation is one
``anima perceive eval --model tracked [--refine --refiner OUT/run] ... --json`` (single-threaded, niced)
written to ``OUT/<name>.json``: ``--val`` the validation carve, plain and refined (with and without the
keypoints' smoothing), clean and noisy, and the refinement iterations of :data:`ITERATIONS` (noisy);
``--test`` the test split, plain and refined, clean and noisy. ``--report`` prints markdown tables of the
JSON files present.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ITERATIONS = (1, 3, 5, 8)  # the unit is trained with 5; more or fewer at inference, picked on validation
SMOOTHING = 0.067  # s: the keypoints the unit reads, smoothed like the estimate (picked on validation)
ROW_NAMES = {"kinematic": "KinPose (kinematic)", "smoothed": "KinPose smoothed", "reference": "... + IK (cmu08)",
             "refined": "... + IK + refinement (kinematic)", "refined_bones": "... with the estimate's bone lengths",
             "tracked": "... + universal tracker (simulated)", "tracked_bones": "... with the estimate's bone lengths"}
METRICS = ("mpjpe", "pa_mpjpe", "accel", "fs", "gp")


def _runs(split: str, smoothing: float) -> dict[str, tuple[str, str, tuple[str, ...]]]:
    out = {}
    for variant in ("noisy", "clean"):
        out[f"{split}_{variant}"] = (split, variant, ())
        out[f"{split}_{variant}_refine"] = (split, variant, ("--refine", "--refine-smoothing", str(smoothing)))
        if split == "val":
            out[f"val_{variant}_refine_nosmooth"] = ("val", variant, ("--refine",))
    if split == "val":
        for n in ITERATIONS:
            out[f"val_noisy_refine_it{n}"] = ("val", "noisy", ("--refine", "--refine-smoothing", str(smoothing),
                                                               "--refine-iterations", str(n)))
    return out


def _anima(*args: str) -> subprocess.CompletedProcess:
    cmd = ["nice", "-n", "19", "anima", *args]
    print("+", " ".join(cmd), flush=True)
    return subprocess.run(cmd, check=True, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})


def evaluate(out: Path, runs: dict, refiner: str) -> None:
    for name, (split, variant, flags) in runs.items():
        path = out / f"{name}.json"
        if path.is_file() and path.stat().st_size:
            continue
        extra = ("--refiner", refiner) if "--refine" in flags else ()
        result = _anima("perceive", "eval", "--dataset", "humaneva", "--model", "tracked", "--input", variant,
                        "--split", split, *flags, *extra, "--json")
        path.write_text(result.stdout)


def _line(label: str, row: dict) -> str:
    return f"| {label} | " + " | ".join(f"{row[m]:.1f}" for m in METRICS) + " |"


def report(out: Path) -> None:
    for split, variant, suffix in [(s, v, x) for s in ("val", "test") for v in ("noisy", "clean")
                                   for x in ("_refine", "_refine_nosmooth")]:
        plain, refined = (out / f"{split}_{variant}.json", out / f"{split}_{variant}{suffix}.json")
        if not (plain.is_file() and refined.is_file()):
            continue
        p, r = json.loads(plain.read_text()), json.loads(refined.read_text())
        print(f"\n### {split}, {variant} input, keypoints smoothed {r.get('evidence_smoothing_s', 0.0):g} s: "
              f"{r['sequences']} sequences, {r['frames']} frames at "
              f"{r['rate_hz']:g} Hz; resets {p['resets']} -> {r['resets']} ({p['resets_per_minute']:.1f} -> "
              f"{r['resets_per_minute']:.1f}/min); fps {r['fps']:.0f} (policy + simulation), refinement "
              f"{r['fps_refine']:.0f} (batched) / {r['fps_refine_streaming']:.0f} (frame by frame), pipeline "
              f"{p['fps_pipeline']:.0f} -> {r['fps_pipeline']:.0f}\n")
        print("| Walk + Jog + Box | " + " | ".join(METRICS) + " |\n|---|" + "---|" * len(METRICS))
        for row in ("kinematic", "smoothed", "reference", "refined", "refined_bones"):
            print(_line(ROW_NAMES[row], r["rows"][row]))
        for label, res in (("unrefined", p), ("refined", r)):
            print(_line(f"{ROW_NAMES['tracked']}, {label}", res["rows"]["tracked"]))
            print(_line(f"{ROW_NAMES['tracked_bones']}, {label}", res["rows"]["tracked_bones"]))
        print("\n| all actions | " + " | ".join(METRICS) + " |\n|---|" + "---|" * len(METRICS))
        for label, res, row in (("IK", r, "reference"), ("IK + refinement", r, "refined"),
                                ("tracked, unrefined", p, "tracked"), ("tracked, refined", r, "tracked")):
            print(_line(label, res["rows"][row]["all_actions"]))
    sweep = {n: out / f"val_noisy_refine_it{n}.json" for n in ITERATIONS}
    if all(p.is_file() for p in sweep.values()):
        print("\n| iterations (val, noisy) | refined " + " | refined ".join(METRICS) + " | tracked mpjpe | resets |")
        print("|---|" + "---|" * (len(METRICS) + 2))
        for n, path in sweep.items():
            res = json.loads(path.read_text())
            row = res["rows"]["refined"]
            print(f"| {n} | " + " | ".join(f"{row[m]:.1f}" for m in METRICS) + f" | {res['mpjpe']:.1f} | "
                  f"{res['resets']} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--train", action="store_true", help="train (or resume) the unit in OUT/run")
    parser.add_argument("--minutes", type=float, default=10.0, help="--train: CPU minutes of training in all")
    parser.add_argument("--val", action="store_true", help="the evaluations on the validation carve")
    parser.add_argument("--test", action="store_true", help="the evaluations on the test split (once, at the end)")
    parser.add_argument("--report", action="store_true", help="print the tables of the evaluations in --out")
    parser.add_argument("--refiner", default=None, help="the unit to evaluate (default: OUT/run)")
    parser.add_argument("--smoothing", type=float, default=SMOOTHING, help="--refine-smoothing of the refined runs")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    run = args.out / "run"
    if args.train:
        resume = ("--resume",) if (run / "checkpoint.pt").is_file() else ()
        print(_anima("perceive", "train-refine", "--out", str(run), "--minutes", str(args.minutes), *resume).stdout)
    refiner = args.refiner or str(run)
    if args.val:
        evaluate(args.out, _runs("val", args.smoothing), refiner)
    if args.test:
        evaluate(args.out, _runs("test", args.smoothing), refiner)
    if args.report:
        report(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
