"""Does a shipped AgentFormer scene model depend on where, which way round or which way in time people walk?

    python3 experiments/traj_transfer_check.py --scene univ --json runs/traj/transfer_univ.json

Issue 11 asks that the shipped univ model clearly beat constant velocity on pedestrian data it never saw.
No other pedestrian dataset is on this machine, so this script builds what it can from the scene's test
files (never trained on: leave-one-out) in the same ``frame id x y`` format, and scores the shipped model
and constant velocity on each with ``anima traj eval --data DIR`` (the command a user with new data runs):

- ``as-is``: the test files;
- ``moved``: every position rotated by 90 degrees and moved by (1000, -500) m (a model reading absolute
  coordinates breaks here);
- ``mirrored``: x -> -x (left- and right-hand traffic swap);
- ``reversed``: the frames in reverse order (people walking the same paths backwards in time: trajectories
  the model never saw, with the same statistics of speed and spacing).

Constant velocity is exactly invariant to the first two, so its rows show what changes in the data; the
model's rows show what it learned that does not transfer. The model is never trained or chosen here.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

TRANSFORMS = ("as-is", "moved", "mirrored", "reversed")


def transform_rows(rows: np.ndarray, name: str) -> np.ndarray:
    """``rows`` ``[R, 4]`` (frame, id, x, y) under one of :data:`TRANSFORMS`."""
    out = rows.copy()
    if name == "moved":
        x, y = rows[:, 2], rows[:, 3]
        out[:, 2], out[:, 3] = -y + 1000.0, x - 500.0
    elif name == "mirrored":
        out[:, 2] = -rows[:, 2]
    elif name == "reversed":
        out[:, 0] = rows[:, 0].max() + rows[:, 0].min() - rows[:, 0]
        out = out[np.lexsort((out[:, 1], out[:, 0]))]
    elif name != "as-is":
        raise ValueError(f"unknown transform {name!r}; one of {TRANSFORMS}")
    return out


def write_transformed(source: Path, dest: Path, name: str) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for path in sorted(source.glob("*.txt")):
        rows = np.loadtxt(path, ndmin=2)
        np.savetxt(dest / path.name, transform_rows(rows, name), fmt=["%g", "%g", "%.4f", "%.4f"], delimiter="\t")


def score(scene: str, data: Path, model: str) -> dict:
    cmd = [sys.executable, "-m", "anima.traj", "eval", "--scene", scene, "--data", str(data), "--model", model,
           "--json"]
    out = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="univ")
    parser.add_argument("--transforms", nargs="+", default=list(TRANSFORMS), choices=TRANSFORMS)
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args()
    from anima.traj.data import split_folder

    source = split_folder(args.scene, "test")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.transforms:
            data = Path(tmp) / name
            write_transformed(source, data, name)
            model, cv = score(args.scene, data, "agentformer"), score(args.scene, data, "cv")
            row = {"transform": name, "items": model["items"], "ade": model["ade"], "fde": model["fde"],
                   "cv_ade": cv["ade"], "cv_fde": cv["fde"], "ade_vs_cv": round(model["ade"] / cv["ade"], 3),
                   "fde_vs_cv": round(model["fde"] / cv["fde"], 3)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    print("| data | items | minADE20 | minFDE20 | CV ADE | CV FDE | ADE / CV | FDE / CV |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['transform']} | {r['items']} | {r['ade']:.4f} | {r['fde']:.4f} | {r['cv_ade']:.4f} | "
              f"{r['cv_fde']:.4f} | {r['ade_vs_cv']:.3f} | {r['fde_vs_cv']:.3f} |")
    if args.json:
        from anima.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps({"scene": args.scene, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
