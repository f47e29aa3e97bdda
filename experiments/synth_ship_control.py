"""Ship a ``train-control`` run's validation-picked tracker, only if it beat the starting tracker on validation.

    nice -n 19 python3 experiments/synth_ship_control.py runs/synth/mix-control

Prints every validation record of the run (iteration, CPU s, resets per tracked motion, MAE, FAE on the
protocol's validation windows), then writes ``best.pt`` as ``assets/pretrained/synthesize/<protocol>_control.pt``
(float16 weight matrices, :func:`anima.track.runs.ship_tracker`), which the synthesis commands then use by
default (:func:`anima.synthesize.checkpoints.default_tracker`). The test split plays no part.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from anima.checkpoint import load_checkpoint
from anima.synthesize.checkpoints import shipped_path
from anima.synthesize.control import BEST_FILE
from anima.track.runs import CHECKPOINT_FILE, ship_tracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="train-control run folder")
    args = parser.parse_args()
    extra = load_checkpoint(args.run / CHECKPOINT_FILE)["extra"]
    protocol, records, best = extra["control"]["protocol"], extra["val"], extra["best"]
    for r in records:
        print(f"it {r['iteration']:4d}  {r['cpu_seconds']:7.0f} CPU s  resets/motion {r['resets_per_motion']:.3f} "
              f"({r['resets']:.0f} / {r['tracked']:.0f})  MAE {r['mae']:.3f}  FAE {r['fae']:.3f}")
    start = records[0]
    print(f"picked: iteration {best['iteration']} (resets/motion {best['resets_per_motion']:.3f}, FAE "
          f"{best['fae']:.3f}); starting tracker: {start['resets_per_motion']:.3f}, FAE {start['fae']:.3f}")
    if best["iteration"] == 0:
        print("not shipped: no fine-tuned checkpoint beat the starting tracker on validation")
        return
    out = ship_tracker(args.run / BEST_FILE, shipped_path(protocol, "control"),
                       info={"run": str(args.run), "picked_on": "validation resets per tracked motion, then FAE",
                             "val": best, "start_val": start})
    print(f"-> {out} ({out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
