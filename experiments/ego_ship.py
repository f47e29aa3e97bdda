"""Ship a PoseReg run's validation-picked weights: ``python experiments/ego_ship.py RUN``.

Keeps only what inference needs (format, arch, stats, best weights, best validation loss and step, CPU seconds,
config) and writes ``src/anima/assets/pretrained/ego/posereg.pt`` atomically, with the checkpoint digest.
"""

from __future__ import annotations

import sys
from pathlib import Path

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.ego.posereg import CHECKPOINT, SHIPPED

KEEP = ("format", "arch", "stats", "best_state", "best_val", "best_step", "step", "seconds", "config")


def main(run: str) -> None:
    ckpt = load_checkpoint(Path(run) / CHECKPOINT)
    save_checkpoint(SHIPPED, {key: ckpt[key] for key in KEEP})
    print(f"{SHIPPED}: best step {ckpt['best_step']} of {ckpt['step']}, validation loss {ckpt['best_val']:.4f}, "
          f"{ckpt['seconds']:.0f} CPU s, {SHIPPED.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main(sys.argv[1])
