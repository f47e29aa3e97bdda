"""Copy a GLAMR run's validation-best weights into the package (float16, no optimizer/RNG state).

    python3 experiments/glamr_ship.py runs/glamr/r1

writes ``src/anima/assets/pretrained/glamr/{infiller,convae,traj_ego,traj_global}.pt``, the models that
``anima glamr eval`` and ``anima glamr run`` use when no ``--run`` is given.
"""

from __future__ import annotations

import sys
from pathlib import Path

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.glamr.config import MODEL_SHARES
from anima.glamr.pipeline import shipped_run

KEEP = ("format", "model", "arch", "stats", "best_val", "step", "seconds", "config")


def ship(run: Path, dest: Path) -> None:
    for name in MODEL_SHARES:
        ck = load_checkpoint(run / f"{name}.pt")
        small = {k: ck[k] for k in KEEP}
        small["best_state"] = {k: v.half() if v.is_floating_point() else v for k, v in ck["best_state"].items()}
        save_checkpoint(dest / f"{name}.pt", small)
        print(f"{name}: step {ck['step']}, {ck['seconds']:.0f} CPU s, best validation {ck['best_val']:.4g}")


if __name__ == "__main__":
    ship(Path(sys.argv[1]), shipped_run())
