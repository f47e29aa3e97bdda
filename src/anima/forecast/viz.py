"""Stick-figure videos of forecast sets (viewing only; evaluation code never imports this module).

Poses are drawn in an oblique orthographic view of root-relative joints (Z up). ``grid``: one panel for
the ground truth and one per shown sample; ``overlay``: all shown samples in one panel, ground truth in black.
The observed frames are drawn in grey in every panel, then each panel continues with its own future.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.atomic import atomic_path
from anima.forecast.data import DatasetSpec, joints_from_pose_vectors

VIEW_DEG = 35.0


def _project(joints: np.ndarray) -> np.ndarray:
    """``[..., J, 3]`` (Z up) -> ``[..., J, 2]`` oblique view."""
    a = np.deg2rad(VIEW_DEG)
    u = joints[..., 0] * np.cos(a) + joints[..., 1] * np.sin(a)
    return np.stack([u, joints[..., 2]], axis=-1)


def _bones(parents: tuple[int, ...]) -> list[tuple[int, int]]:
    return [(j, p) for j, p in enumerate(parents) if p >= 0]


def render_frames(
    window: np.ndarray,
    futures: np.ndarray,
    spec: DatasetSpec,
    layout: str = "grid",
    title: str = "",
    max_show: int = 10,
    size: float = 2.0,
) -> list[np.ndarray]:
    """RGB frames ``[H, W, 3] uint8`` for ``window [t_total, V]`` (past + ground truth) and ``futures [K, T, V]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if layout not in ("grid", "overlay"):
        raise ValueError(f"layout must be grid or overlay, got {layout!r}")
    futures = futures[:max_show]
    t_his = spec.t_his
    gt = _project(joints_from_pose_vectors(window))  # [T_total, J, 2]
    samples = _project(joints_from_pose_vectors(futures))  # [K, T, J, 2]
    bones = _bones(spec.parents)
    lim = max(np.abs(gt).max(), np.abs(samples).max()) * 1.05
    panels = 1 if layout == "overlay" else 1 + len(futures)
    cols = min(panels, 6)
    rows = (panels + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(size * cols, size * rows + 0.4), squeeze=False)
    for ax in axes.flat:
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.axis("off")
    for ax in axes.flat[panels:]:
        ax.set_visible(False)
    colors = plt.cm.tab10(np.arange(len(futures)) % 10)
    lines = []
    if layout == "grid":
        targets = [(axes.flat[0], None, "black")] + [(axes.flat[i + 1], i, colors[i]) for i in range(len(futures))]
        axes.flat[0].set_title("ground truth", fontsize=8)
        for i in range(len(futures)):
            axes.flat[i + 1].set_title(f"sample {i + 1}", fontsize=8)
    else:
        targets = [(axes.flat[0], i, colors[i]) for i in range(len(futures))] + [(axes.flat[0], None, "black")]
    for ax, idx, color in targets:
        segs = [
            ax.plot([], [], color=color, lw=1.5, alpha=1.0 if idx is None or layout == "grid" else 0.6)[0]
            for _ in bones
        ]
        lines.append((idx, color, segs))
    fig.suptitle(title, fontsize=9)
    frames = []
    for t in range(spec.t_total):
        for idx, color, segs in lines:
            if t < t_his:
                pose, col = gt[t], "grey"
            else:
                pose, col = (gt[t], "black") if idx is None else (samples[idx, t - t_his], color)
            for (j, p), seg in zip(bones, segs, strict=True):
                seg.set_data([pose[j, 0], pose[p, 0]], [pose[j, 1], pose[p, 1]])
                seg.set_color(col)
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return frames


def write_forecast_video(
    path: str | Path,
    window: np.ndarray,
    futures: np.ndarray,
    spec: DatasetSpec,
    layout: str = "grid",
    title: str = "",
    max_show: int = 10,
) -> Path:
    """Write the stick-figure animation to ``path`` (.mp4 via ffmpeg, or .gif) atomically, at the data's fps."""
    import imageio.v2 as imageio

    frames = render_frames(window, futures, spec, layout, title, max_show)
    h, w = frames[0].shape[:2]
    frames = [f[: h - h % 2, : w - w % 2] for f in frames]  # even sizes for yuv420p
    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".gif":
            imageio.mimwrite(tmp, frames, duration=1.0 / spec.fps)
        else:
            imageio.mimwrite(tmp, frames, fps=spec.fps, macro_block_size=1)
    return path
