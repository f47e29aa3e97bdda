"""Figures of forecasts: past, ground truth and the K samples of a few windows. Never imported by eval."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.atomic import atomic_path
from anima.traj.batching import collate
from anima.traj.data import Window


def pick_windows(windows: list[Window], count: int) -> list[Window]:
    """``count`` windows spread over the sequence, preferring ones with several agents."""
    crowded = [w for w in windows if w.num_agents >= 2] or windows
    idx = np.linspace(0, len(crowded) - 1, min(count, len(crowded))).round().astype(int)
    return [crowded[i] for i in idx]


def plot_windows(forecaster, windows: list[Window], path: str | Path, k: int = 20, count: int = 4,
                 title: str = "") -> Path:
    """Draw ``count`` windows (one panel each) to a PNG at ``path`` (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = pick_windows(windows, count)
    fig, axes = plt.subplots(1, len(chosen), figsize=(4.2 * len(chosen), 4.2), squeeze=False)
    for ax, w in zip(axes[0], chosen, strict=True):
        batch = collate([w], with_future=False)
        pred = forecaster(batch.obs, batch.valid, k)[:, 0].numpy()  # [K, N, T, 2]
        for n in range(w.num_agents):
            color = f"C{n % 10}"
            for s in range(k):
                traj = np.concatenate([w.obs[n, -1:], pred[s, n]])
                ax.plot(traj[:, 0], traj[:, 1], color=color, alpha=0.25, lw=0.8)
            ax.plot(w.obs[n, :, 0], w.obs[n, :, 1], color="k", lw=2)
            gt = np.concatenate([w.obs[n, -1:], w.fut[n]])
            ax.plot(gt[:, 0], gt[:, 1], color=color, lw=2, ls="--")
        ax.set_title(f"{w.source} frame {w.start_frame:g}, {w.num_agents} agents", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(f"{title}\nblack: past 3.2 s, dashed: true future 4.8 s, thin: samples", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
