"""Learning curves, checkpoint choice (validation only), shipping and the final evaluations of a tracker run.

    python3 experiments/track_report.py RUN [--ship] [--final] [--data ../shared/data] [--out docs/results/track]

- Always: the learning curves of ``experiments/track_train.sh`` (``RUN/curve-val.jsonl``,
  ``RUN/curve-test.jsonl``: success and MPJPE after every chunk) as a markdown table and
  ``OUT/learning_curve.png`` (success against training hours), and the checkpoint the validation carve
  picks: the highest validation success, ties broken by the lower validation MPJPE. The test curve is
  printed for the learning-curve plot only; it never enters the choice.
- ``--ship``: write that checkpoint as the shipped tracker (``assets/pretrained/track/tracker.pt``,
  :func:`anima.track.runs.ship_tracker`).
- ``--ablation NAME=RUN`` (repeatable): the equal-steps table. Each ablation run holds ``eval-val.json`` and
  ``eval-test.json`` (``anima track eval RUN --json`` on RUN's validation carve and the test split); the main
  run's row is its curve row at the same iteration count.
- ``--final``: evaluate the shipped tracker once on the train split, the test split (per category) and the
  clips of other skeletons: the iClone-rig BVH of CMU subjects 01-07 (split into takes that are in
  cmu_amc_large's train split, i.e. the same capture on another rig, and takes that are not) and the
  DeepMimic clips (their own humanoid). Writes ``OUT/eval-<set>.json`` (the iClone lists go to RUN).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from anima.atomic import atomic_write_text
from anima.paths import PRETRAINED
from anima.track.runs import ship_tracker

SHIPPED = PRETRAINED / "track" / "tracker.pt"


def read_curve(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []


def pick_checkpoint(run: Path, val: list[dict]) -> tuple[Path, dict]:
    """The saved candidate with the best validation row (success, then lower MPJPE)."""
    candidates = {float(m.group(1)): p for p in run.glob("checkpoint-*min.pt")
                  if (m := re.fullmatch(r"checkpoint-([\d.]+)min\.pt", p.name))}
    rows = [r for r in val if any(abs(r["train_minutes"] - minutes) < 0.2 for minutes in candidates)]
    if not rows:
        raise SystemExit(f"{run}: no checkpoint-*min.pt with a validation row yet")
    best = max(rows, key=lambda r: (r["success_rate"], -r["mpjpe_mm"]))
    minutes = min(candidates, key=lambda m: abs(m - best["train_minutes"]))
    return candidates[minutes], best


def curve_table(val: list[dict], test: list[dict]) -> str:
    lines = ["| training h | iterations | val success | val MPJPE mm | test success | test MPJPE mm | "
             "test global mm | test success w/o residual |", "|---|---|---|---|---|---|---|---|"]
    for v, t in zip(val, test, strict=False):
        lines.append(f"| {v['train_minutes'] / 60:.2f} | {v['iterations']} | {v['success_rate']:.3f} | "
                     f"{v['mpjpe_mm']:.1f} | {t['success_rate']:.3f} | {t['mpjpe_mm']:.1f} | "
                     f"{t['mpjpe_global_mm']:.1f} | {t['success_rate_no_residual']:.3f} |")
    return "\n".join(lines)


def ablation_table(main_val: list[dict], main_test: list[dict], ablations: list[str]) -> str:
    """Main run vs each ablation at the ablations' iteration count (val and test, success and MPJPE)."""
    rows = []
    for spec in ablations:
        name, _, run = spec.rpartition("=")
        val, test = (json.loads((Path(run) / f"eval-{split}.json").read_text()) for split in ("val", "test"))
        rows.append((name, val, test))
    iterations = {val["iterations"] for _, val, _ in rows}
    if len(iterations) != 1:
        raise SystemExit(f"ablations at different iteration counts: {sorted(iterations)}")
    steps = iterations.pop()
    main = [(v, t) for v, t in zip(main_val, main_test, strict=False) if v["iterations"] == steps]
    if not main:
        raise SystemExit(f"the main run has no curve row at {steps} iterations")
    rows.insert(0, ("main (RFC-implicit, K = 5 frames)", *main[0]))
    lines = ["| variant | iterations | val success | val MPJPE mm | test success | test MPJPE mm | "
             "test success w/o residual |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {name} | {v['iterations']} | {v['success_rate']:.3f} | {v['mpjpe_mm']:.1f} | "
              f"{t['success_rate']:.3f} | {t['mpjpe_mm']:.1f} | {t['success_rate_no_residual']:.3f} |"
              for name, v, t in rows]
    return "\n".join(lines)


def plot_curve(val: list[dict], test: list[dict], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for rows, label in ((val, "validation carve (train subjects)"), (test, "test split (unseen clips)")):
        ax.plot([r["train_minutes"] / 60 for r in rows], [r["success_rate"] for r in rows], "o-", label=label)
    ax.set(xlabel="training wall-clock hours (2-core CPU)", ylabel="success rate", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    tmp.replace(out)


def iclone_lists(data: Path, out: Path) -> dict[str, Path]:
    """iClone BVH takes split by whether cmu_amc_large's train split holds the same CMU take."""
    train = {Path(line).stem for line in (data / "mocap/cmu_amc_large/splits/train.txt").read_text().split()}
    seen, unseen = [], []
    for bvh in sorted((data / "mocap/cmu_bvh_iclone/subjects").glob("*/*.bvh")):
        subject, trial = bvh.stem.split("_")
        (seen if f"{int(subject):02d}_{trial}" in train else unseen).append(str(bvh.resolve()))
    lists = {}
    for name, paths in (("iclone_train_takes", seen), ("iclone_other_takes", unseen)):
        lists[name] = out / f"{name}.txt"
        atomic_write_text(lists[name], "\n".join(paths) + "\n")
    return lists


def evaluate_all(tracker: Path, jobs: dict[str, tuple[list[str], Path | None]], out: Path,
                 parallel: int = 2) -> None:
    """``anima track eval --json`` of each named clip set, ``parallel`` at a time (each is one thread)."""
    pending, running = list(jobs.items()), []
    while pending or running:
        while pending and len(running) < parallel:
            name, (clips, categories) = pending.pop(0)
            cmd = [sys.executable, "-m", "anima.cli", "track", "eval", str(tracker), "--clips", *clips, "--json"]
            cmd += ["--categories", str(categories)] if categories else []
            running.append((name, subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)))
        name, proc = running.pop(0)
        stdout, _ = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"evaluation {name} failed ({proc.returncode})")
        metrics = json.loads(stdout)
        atomic_write_text(out / f"eval-{name}.json", json.dumps(metrics, indent=1))
        print(f"{name}: {metrics['clips']} clips, {metrics['frames']} frames, success {metrics['success_rate']:.3f}, "
              f"MPJPE {metrics['mpjpe_mm']:.1f} mm, global {metrics['mpjpe_global_mm']:.1f} mm, "
              f"w/o residual {metrics['success_rate_no_residual']:.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--ship", action="store_true")
    ap.add_argument("--final", action="store_true")
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--out", type=Path, default=Path("docs/results/track"))
    ap.add_argument("--ablation", action="append", default=[], metavar="NAME=RUN")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    val, test = read_curve(args.run / "curve-val.jsonl"), read_curve(args.run / "curve-test.jsonl")
    print(curve_table(val, test))
    if val:
        plot_curve(val, test, args.out / "learning_curve.png")
    if args.ablation:
        print(ablation_table(val, test, args.ablation))
    checkpoint, row = pick_checkpoint(args.run, val)
    print(f"picked on validation: {checkpoint.name} (val success {row['success_rate']:.3f}, "
          f"MPJPE {row['mpjpe_mm']:.1f} mm)")
    if args.ship:
        info = {"checkpoint": checkpoint.name, "picked_on": "validation carve", "val": row}
        path = ship_tracker(checkpoint, SHIPPED, info=info)
        print(f"shipped {path} ({path.stat().st_size / 1e6:.2f} MB)")
    if args.final:
        splits = args.data / "mocap/cmu_amc_large/splits"
        manifest = splits.parent / "manifest.csv"
        jobs = {"train": ([str(args.run / "train.txt")], manifest), "test": ([str(splits / "test.txt")], manifest),
                "deepmimic": ([str(args.data / "mocap/deepmimic/motions")], None)}
        jobs.update({name: ([str(path)], None) for name, path in iclone_lists(args.data, args.run).items()})
        evaluate_all(SHIPPED, jobs, args.out)


if __name__ == "__main__":
    main()
