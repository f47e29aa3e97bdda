"""Learning curves of several imitation runs in one PNG (from each run's progress.csv)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path

PANELS = (("charts/episode_return", "episode return"), ("reward/imitation", "imitation reward per step"),
          ("charts/episode_length", "episode length (steps)"))


def read_progress(run: Path) -> dict[str, np.ndarray]:
    path = Path(run) / "progress.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{run}: no progress.csv")
    with open(path) as f:
        rows = list(csv.DictReader(f))
    cols = rows[0].keys() if rows else []
    return {c: np.array([float(r[c]) if r[c] not in ("", None) else np.nan for r in rows]) for c in cols}


def plot_runs(runs: list[Path], out: str | Path, x: str = "env_steps", labels: list[str] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(5 * len(PANELS), 3.6))
    for k, run in enumerate(runs):
        prog = read_progress(run)
        label = labels[k] if labels else Path(run).name
        for ax, (key, title) in zip(axes, PANELS, strict=True):
            if key in prog:
                ax.plot(prog[x] / (1e6 if x == "env_steps" else 60.0), prog[key], label=label, lw=1.4)
            ax.set_title(title)
            ax.set_xlabel("policy steps (M)" if x == "env_steps" else "minutes")
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
