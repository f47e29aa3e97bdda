"""The humanoid fitted to the estimate (``--body``): evaluate ``--model tracked --refine`` on each body and print
the tables of docs/results/perceive.md (part 4).

    nice -n 19 python3 experiments/perceive_body.py --out /work/runs/perceive/body --val      # the choice
    nice -n 19 python3 experiments/perceive_body.py --out /work/runs/perceive/body --test --body B   # once
    nice -n 19 python3 experiments/perceive_body.py --out /work/runs/perceive/body --report

Every evaluation is one ``anima perceive eval --dataset humaneva --model tracked --refine --body B --split S
--input noisy|clean --json`` (the shipped KinPose, refinement unit and tracker; single-threaded, niced) written
to ``OUT/<split>_<input>_<body>[_limitL].json`` (an existing file is kept; ``--body-limit L`` for the fitted
bodies, in the file name). ``--val``: every body of
:data:`anima.perceive.config.BODIES` on the validation carve; ``--test``: ``--body`` (the one validation
picked) and ``cmu08`` (the row it replaces, re-run on this machine) on the test split.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from perceive_refine import METRICS, _anima

from anima.perceive.config import BODIES, BODY_LIMIT

ROWS = (("tracked", "humanoid (simulated)"), ("tracked_bones", "... with the estimate's bone lengths"),
        ("refined", "refined reference (kinematic)"), ("reference", "IK reference (kinematic)"))


def _name(body: str, limit: float) -> str:
    return body if body == "cmu08" else f"{body}_limit{limit:g}"


def evaluate(out: Path, split: str, bodies: tuple[str, ...], limit: float, variants: tuple[str, ...]) -> None:
    for variant in variants:
        for body in bodies:
            path = out / f"{split}_{variant}_{_name(body, limit)}.json"
            if path.is_file() and path.stat().st_size:
                continue
            result = _anima("perceive", "eval", "--dataset", "humaneva", "--model", "tracked", "--refine",
                            "--body", body, "--body-limit", str(limit), "--input", variant, "--split", split,
                            "--json")
            path.write_text(result.stdout)


def report(out: Path) -> None:
    for split in ("val", "test"):
        for variant in ("noisy", "clean"):
            found = {p.stem.split("_", 2)[2]: json.loads(p.read_text())
                     for p in sorted(out.glob(f"{split}_{variant}_*.json"))}
            if not found:
                continue
            first = next(iter(found.values()))
            print(f"\n### {split}, {variant} input: {first['sequences']} sequences, {first['frames']} frames at "
                  f"{first['rate_hz']:g} Hz (Walk + Jog + Box; KinPose {first['rows']['kinematic']['mpjpe']:.1f})\n")
            print("| body | row | " + " | ".join(METRICS) + " | resets |\n|---|---|" + "---|" * (len(METRICS) + 1))
            for body, res in found.items():
                for row, label in ROWS:
                    values = " | ".join(f"{res['rows'][row][m]:.1f}" for m in METRICS)
                    resets = f"{res['resets']} ({res['resets_per_minute']:.1f}/min)" if row == "tracked" else ""
                    print(f"| {body} | {label} | {values} | {resets} |")
            print("\n| body | all actions: tracked mpjpe | fps (policy + simulation) | fps_pipeline |")
            print("|---|---|---|---|")
            for body, res in found.items():
                print(f"| {body} | {res['rows']['tracked']['all_actions']['mpjpe']:.1f} | {res['fps']:.0f} | "
                      f"{res['fps_pipeline']:.0f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--val", action="store_true", help="every body on the validation carve")
    parser.add_argument("--test", action="store_true", help="--body and cmu08 on the test split (once, at the end)")
    parser.add_argument("--body", choices=BODIES, default=None,
                        help="--test: the body validation picked; --val: only this body (default: all)")
    parser.add_argument("--body-limit", type=float, default=BODY_LIMIT, help="the fitted bodies' --body-limit")
    parser.add_argument("--input", choices=("noisy", "clean"), default=None, help="only this input (default both)")
    parser.add_argument("--report", action="store_true", help="print the tables of the evaluations in --out")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    variants = (args.input,) if args.input else ("noisy", "clean")
    if args.val:
        evaluate(args.out, "val", tuple((args.body and (args.body,)) or BODIES), args.body_limit, variants)
    if args.test:
        if args.body is None:
            parser.error("--test needs --body (the one the validation carve picked)")
        evaluate(args.out, "test", tuple(dict.fromkeys((args.body, "cmu08"))), args.body_limit, variants)
    if args.report:
        report(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
