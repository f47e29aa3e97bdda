"""Markdown tables from ``runs/traj-results/*.json`` (written by ``experiments/traj_train_all.py``).

Usage: ``python experiments/traj_report.py`` prints the minADE20/minFDE20 table (AgentFormer, stage-1 prior
sampling, no-agent-aware ablation, constant velocity, thesis targets) and the training wall-clock table.
Constant velocity is computed here directly (it needs no training).
"""

from __future__ import annotations

import json
from pathlib import Path

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
THESIS = {"eth": (0.45, 0.75), "hotel": (0.14, 0.22), "univ": (0.25, 0.45), "zara1": (0.18, 0.30),
          "zara2": (0.14, 0.24)}
RESULTS = Path("runs/traj-results")


def _load(name: str) -> dict | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _cv() -> dict[str, tuple[float, float]]:
    from anima.traj.data import load_split
    from anima.traj.inference import constant_velocity_forecaster, evaluate

    out = {}
    for s in SCENES:
        score = evaluate(constant_velocity_forecaster, load_split(s, "test"), k=1)
        out[s] = (score.ade, score.fde)
    return out


def _row(label: str, values: dict[str, tuple[float, float] | None]) -> str:
    cells = [f"{values[s][0]:.3f} / {values[s][1]:.3f}" if values.get(s) else "-" for s in SCENES]
    if all(values.get(s) for s in SCENES):
        ade = sum(values[s][0] for s in SCENES) / len(SCENES)
        fde = sum(values[s][1] for s in SCENES) / len(SCENES)
        cells.append(f"**{ade:.3f} / {fde:.3f}**")
    else:
        cells.append("-")
    return f"| {label} | " + " | ".join(cells) + " |"


def main() -> None:
    def pick(name: str) -> dict[str, tuple[float, float] | None]:
        out = {}
        for s in SCENES:
            r = _load(name.format(s=s))
            out[s] = (r["ade"], r["fde"]) if r else None
        return out

    print("| method (minADE20 / minFDE20, m) | " + " | ".join(SCENES) + " | average |")
    print("|---|" + "---|" * (len(SCENES) + 1))
    print(_row("AgentFormer, shipped (stage 2 sampler)", pick("{s}_agentformer")))
    print(_row("AgentFormer stage 1 only (K prior samples)", pick("{s}_stage1")))
    print(_row("w/o agent-aware attention, stage 1 (K prior samples)", pick("{s}_noaa_stage1")))
    print(_row("w/o agent-aware attention, stage 1, same steps as the full stage 1", pick("{s}_noaa_equal_steps")))
    print(_row("constant velocity", _cv()))
    print(_row("thesis AgentFormer (target)", dict(THESIS)))
    print()
    print("| scene | stage 1 train s (steps, epochs) | stage 1 wall s | stage 2 train s (steps, epochs) | "
          "stage 2 wall s | ablation stage 1 train s (steps) | test s/window (batched, K=20) |")
    print("|---|---|---|---|---|---|---|")
    for s in SCENES:
        cells = []
        for name in (f"{s}_train_stage1", f"{s}_train_stage2"):
            r = _load(name)
            cells += ([f"{r['train_s']:.0f} ({r['steps']}, {r['last_log']['epoch']})", f"{r['wall_s_this_call']:.0f}"]
                      if r else ["-", "-"])
        r = _load(f"{s}_noaa_train_stage1")
        cells.append(f"{r['train_s']:.0f} ({r['steps']})" if r else "-")
        r = _load(f"{s}_agentformer")
        cells.append(f"{r['seconds_per_window']:.4f}" if r else "-")
        print(f"| {s} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
