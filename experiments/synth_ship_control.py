"""Ship a ``train-control`` run's validation-picked tracker, only if it beat the starting tracker on validation.

    nice -n 19 python3 experiments/synth_ship_control.py runs/synth/mix-control [--recheck 48] [--ship]

Prints the run's training episodes per block of iterations (``progress.csv``: mean segments completed and
length of the episodes that ended) and every validation record (iteration, CPU s, resets per tracked
motion, MAE, FAE on the protocol's validation windows). With ``--recheck N`` it scores the picked ``best.pt``
and the starting tracker again on N validation windows (more than the run's periodic validations used, so a
pick that won by the noise of a few windows shows it). ``--ship`` ships the pick if it beat the starting
tracker (and, with ``--recheck``, has fewer resets per motion there as well): it writes ``best.pt`` as
``assets/pretrained/synthesize/<protocol>_control.pt`` (float16 weight matrices,
:func:`anima.track.runs.ship_tracker`), which the synthesis commands then use by default
(:func:`anima.synthesize.checkpoints.default_tracker`). The test split plays no part.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import torch

from anima.checkpoint import load_checkpoint
from anima.synthesize.checkpoints import Predictor, shipped_path
from anima.synthesize.control import BEST_FILE, validate
from anima.synthesize.data import load_protocol
from anima.synthesize.evaluate import spread_subset
from anima.track.runs import CHECKPOINT_FILE, load_tracker, ship_tracker


def recheck(run: Path, control: dict, windows: int) -> bool:
    """Score the starting tracker and ``best.pt`` on ``windows`` validation windows; True if the pick wins."""
    torch.set_num_threads(1)
    protocol = control["protocol"]
    predictor = Predictor.load(control["kappa"] or shipped_path(protocol, "kappa"))
    val = spread_subset(load_protocol(protocol).val_windows, windows)
    scores = {}
    for name, where in (("starting tracker", control["tracker"]), ("picked", str(run / BEST_FILE))):
        cfg, policy, _ = load_tracker(where)
        scores[name] = validate(policy, cfg.env_config(), predictor, val, control["val_samples"])
        r = scores[name]
        print(f"recheck on {len(val)} validation windows, {name}: resets/motion {r['resets_per_motion']:.3f} "
              f"({r['resets']:.0f} / {r['tracked']:.0f})  MAE {r['mae']:.3f}  FAE {r['fae']:.3f}")
    return scores["picked"]["resets_per_motion"] < scores["starting tracker"]["resets_per_motion"]


def training_blocks(run: Path, block: int = 8) -> None:
    rows = list(csv.DictReader(open(run / "progress.csv")))
    for b in range(0, len(rows), block):
        part = rows[b : b + block]
        segments = np.mean([float(r["synth/segments"]) for r in part])
        length = np.mean([float(r["charts/episode_length"]) for r in part])
        print(f"iterations {part[0]['iteration']}-{part[-1]['iteration']}: episodes completed {segments:.3f} "
              f"segments, {length:.1f} steps (means of the iterations' ended episodes)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="train-control run folder")
    parser.add_argument("--recheck", type=int, default=0, help="validation windows of a second comparison (0: none)")
    parser.add_argument("--ship", action="store_true", help="write the pick into the package if it won")
    args = parser.parse_args()
    extra = load_checkpoint(args.run / CHECKPOINT_FILE)["extra"]
    protocol, records, best = extra["control"]["protocol"], extra["val"], extra["best"]
    training_blocks(args.run)
    for r in records:
        print(f"it {r['iteration']:4d}  {r['cpu_seconds']:7.0f} CPU s  resets/motion {r['resets_per_motion']:.3f} "
              f"({r['resets']:.0f} / {r['tracked']:.0f})  MAE {r['mae']:.3f}  FAE {r['fae']:.3f}")
    start = records[0]
    print(f"picked: iteration {best['iteration']} (resets/motion {best['resets_per_motion']:.3f}, FAE "
          f"{best['fae']:.3f}); starting tracker: {start['resets_per_motion']:.3f}, FAE {start['fae']:.3f}")
    if best["iteration"] == 0:
        print("not shipped: no fine-tuned checkpoint beat the starting tracker on validation")
        return
    if args.recheck and not recheck(args.run, extra["control"], args.recheck):
        print("not shipped: the pick did not beat the starting tracker on the larger validation set")
        return
    if not args.ship:
        return
    out = ship_tracker(args.run / BEST_FILE, shipped_path(protocol, "control"),
                       info={"run": str(args.run), "picked_on": "validation resets per tracked motion, then FAE",
                             "val": best, "start_val": start})
    print(f"-> {out} ({out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
