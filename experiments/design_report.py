"""Evaluate the design runs, plot learning curves and designs, ship the Transform2Act runs.

    python3 experiments/design_report.py [--runs runs/design] [--ship]

Writes docs/figures/design_<env>.png (episode return vs env steps), docs/figures/design_designs.png (the
final designs), experiments/design_results.json (one record per run: deterministic evaluation over 5
episodes, design summary, env steps, minutes), and with --ship assets/pretrained/design/<env>.pt.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import anima  # noqa: F401  (chooses the headless GL backend before mujoco)
from anima.design.envs import env_names
from anima.design.runs import SHIPPED_DIR, load_run, ship
from anima.design.train import evaluate_design
from anima.design.viz import design_picture, learning_curve, plot_curves
from anima.render import write_png

LABELS = {"t2a": "Transform2Act", "rgs": "random graph search", "nognn": "Transform2Act w/o GNN"}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=Path, default=Path("runs/design"))
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--ship", action="store_true")
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    args.figures.mkdir(parents=True, exist_ok=True)
    records, pictures = [], []
    for env in env_names():
        runs = {}
        for key, label in LABELS.items():
            run = args.runs / f"{key}-{env}"
            if (run / "summary.json").is_file():
                runs[label] = run
        if not runs:
            continue
        plot_curves(runs, args.figures / f"design_{env}.png", title=env)
        for label, run in runs.items():
            loaded = load_run(run)
            metrics = evaluate_design(loaded.policy, loaded.cfg, loaded.design, episodes=args.episodes)
            x, y = learning_curve(run)
            rec = {"env": env, "method": label, "run": str(run), **metrics,
                   "num_joints": loaded.design.num_joints, "design": loaded.design.summary(),
                   "env_steps": int(x[-1]) if len(x) else 0,
                   "train_return_last3": float(np.mean(y[-3:])) if len(y) else None,
                   "train_minutes": loaded.info.get("train_minutes")}
            records.append(rec)
            print(json.dumps(rec), flush=True)
            frame = design_picture(env, loaded.design, 320, 240)
            pictures.append(frame)
            if args.ship and label == "Transform2Act":
                path = ship(run, SHIPPED_DIR / f"{env}.pt")
                print(f"shipped {path} ({path.stat().st_size / 1e6:.2f} MB)")
    if pictures:
        rows = [np.concatenate(pictures[i:i + 3] + [np.zeros_like(pictures[0])] * (3 - len(pictures[i:i + 3])), 1)
                for i in range(0, len(pictures), 3)]
        write_png(args.figures / "design_designs.png", np.concatenate(rows, 0))
    Path("experiments/design_results.json").write_text(json.dumps(records, indent=1) + "\n")


if __name__ == "__main__":
    main()
