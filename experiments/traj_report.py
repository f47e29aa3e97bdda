"""The minADE20 / minFDE20 table of docs/results/traj.md, regenerated from the shipped checkpoints.

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/traj_report.py [--split test|val] [--json OUT.json]

Scores every shipped ``src/anima/assets/pretrained/traj/<scene>.ckpt`` and the constant-velocity baseline
with the same code path as ``anima traj eval --scene SCENE [--model cv] --split SPLIT --json`` (K = 20,
noise seed 0), then prints the markdown rows (average = mean of the five scene values) beside the thesis
targets. ``--json`` also writes the raw numbers.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
THESIS = {"eth": (0.45, 0.75), "hotel": (0.14, 0.22), "univ": (0.25, 0.45), "zara1": (0.18, 0.30),
          "zara2": (0.14, 0.24)}


def score_all(split: str) -> dict[str, dict[str, tuple[float, float]]]:
    import torch

    from anima.traj.commands import resolve_checkpoint
    from anima.traj.data import load_split
    from anima.traj.inference import constant_velocity_forecaster, evaluate, load_forecast

    torch.set_num_threads(1)
    out: dict[str, dict[str, tuple[float, float]]] = {"shipped": {}, "cv": {}}
    for scene in SCENES:
        windows = load_split(scene, split)
        for name, forecaster in (("shipped", load_forecast(resolve_checkpoint(None, scene))),
                                 ("cv", constant_velocity_forecaster)):
            s = evaluate(forecaster, windows, k=20)
            out[name][scene] = (round(s.ade, 4), round(s.fde, 4))
            print(json.dumps({"scene": scene, "row": name, "split": split, "ade": s.ade, "fde": s.fde}), flush=True)
    return out


def row(label: str, values: dict[str, tuple[float, float]]) -> str:
    cells = [f"{values[s][0]:.3f} / {values[s][1]:.3f}" for s in SCENES]
    ade = sum(values[s][0] for s in SCENES) / len(SCENES)
    fde = sum(values[s][1] for s in SCENES) / len(SCENES)
    return f"| {label} | " + " | ".join(cells) + f" | **{ade:.3f} / {fde:.3f}** |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=("test", "val"), default="test")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    scores = score_all(args.split)
    if args.json:
        args.json.write_text(json.dumps(scores, indent=1) + "\n")
    print(f"| method (minADE20 / minFDE20, m, {args.split}) | " + " | ".join(SCENES) + " | average |")
    print("|---|" + "---|" * (len(SCENES) + 1))
    print(row("AgentFormer, shipped", scores["shipped"]))
    print(row("constant velocity", scores["cv"]))
    print(row("thesis AgentFormer (target)", THESIS))


if __name__ == "__main__":
    main()
