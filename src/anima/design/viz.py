"""Videos and pictures of designs, and learning curves (never imported by training or evaluation).

- :func:`render_design_episode`: an MP4 of the deterministic controller driving a design;
- :func:`design_picture`: one RGB frame of a design at rest (for docs);
- :func:`learning_curve` / :func:`mean_curve` / :func:`plot_curves`: the periodic evaluation (``eval.csv``:
  forward distance or reward, mean or sampled controls) against env steps, mean +- std over seeds; random
  search is drawn as the best member so far at each cumulative env step (members run one after another),
  as the thesis plots its baselines' best agent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

CAMERAS = {"xz": {"azimuth": 90.0, "elevation": -10.0, "distance": 3.0},
           "xy": {"azimuth": 90.0, "elevation": -89.0, "distance": 3.0},
           "3d": {"azimuth": 135.0, "elevation": -25.0, "distance": 3.5}}


def _renderer(env: Any, width: int, height: int):
    from anima.render import Renderer

    cam = CAMERAS[env.spec.world.plane]
    return Renderer(env.sim.model, width=width, height=height, track_body=1, **cam)


def render_design_episode(policy: Any, cfg: Any, design: Any, out: str | Path, width: int = 480,
                          height: int = 360, seed: int = 0) -> dict[str, float]:
    """Run one deterministic episode of ``design`` and write it to ``out`` (MP4, control rate 25 fps)."""
    from anima.design.envs import DesignEnv
    from anima.render import write_video

    env = DesignEnv(cfg.env, fixed_design=design.to_dict(), max_exec_steps=cfg.max_exec_steps, reset_noise=0.0)
    obs, _ = env.reset(seed=seed)
    renderer = _renderer(env, width, height)
    frames = [renderer.render(env.sim.data)]
    total, steps = 0.0, 0
    while True:
        actions, _ = policy.act([obs], deterministic=True)
        obs, r, term, trunc, info = env.step(actions[0])
        total += r
        steps += 1
        frames.append(renderer.render(env.sim.data))
        if term or trunc:
            break
    renderer.close()
    fps = 1.0 / (env.spec.frame_skip * env.spec.world.timestep)
    write_video(out, frames, fps=fps)
    return {"frames": len(frames), "reward": total, "distance_m": float(info.get("x", 0.0)), "steps": steps}


def design_picture(env_name: str, design: Any, width: int = 320, height: int = 240) -> np.ndarray:
    """A frame ``[H, W, 3]`` of ``design`` at rest in its world."""
    from anima.design.envs import DesignEnv

    env = DesignEnv(env_name, fixed_design=design.to_dict(), reset_noise=0.0)
    env.reset(seed=0)
    renderer = _renderer(env, width, height)
    frame = renderer.render(env.sim.data)
    renderer.close()
    return frame


def learning_curve(run_dir: str | Path, metric: str = "distance_mean") -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps[K], value[K])`` of one run from its ``eval.csv`` (``metric``: distance_mean, reward_mean,
    distance_sampled or reward_sampled). Random search (``member<k>/`` runs, one after another): the best
    member so far at each cumulative env step, as the thesis plots its baselines' best agent."""
    from anima.design.train import read_eval

    run_dir = Path(run_dir)
    members = sorted(run_dir.glob("member*/eval.csv"), key=lambda p: int(p.parent.name[6:]))
    if not members:
        rows = read_eval(run_dir)
        return np.array([r["env_steps"] for r in rows]), np.array([r[metric] for r in rows])
    xs, ys, offset, best = [], [], 0.0, -np.inf
    for path in members:
        rows = read_eval(path.parent)
        for r in rows:
            xs.append(offset + r["env_steps"])
            ys.append(max(best, r[metric]))
        if rows:
            best = max(best, rows[-1][metric])
            offset += rows[-1]["env_steps"]
    return np.array(xs), np.array(ys)


def mean_curve(runs: list[str | Path], metric: str = "distance_mean", points: int = 50
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(env_steps[P], mean[P], std[P])`` over seeds: each run's curve held constant between evaluations
    (a step function) on a common grid up to the shortest run's last evaluation."""
    curves = [c for c in (learning_curve(r, metric) for r in runs) if len(c[0])]
    if not curves:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    end = min(float(x[-1]) for x, _ in curves)
    grid = np.linspace(min(float(x[0]) for x, _ in curves), end, points)
    values = []
    for x, y in curves:
        idx = np.clip(np.searchsorted(x, grid, side="right") - 1, 0, len(x) - 1)
        values.append(y[idx])
    values = np.stack(values)
    return grid, values.mean(0), values.std(0)


def plot_curves(runs: dict[str, list[str | Path]], out: str | Path, title: str = "",
                metric: str = "distance_mean", ylabel: str = "forward distance (m), mean control") -> None:
    """One PNG: per label, the mean +- std over its runs (seeds) of ``metric`` against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from anima.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, group in runs.items():
        x, mean, std = mean_curve(group, metric)
        if len(x):
            line = ax.plot(x / 1e3, mean, label=f"{label} ({len(group)} seed{'s' if len(group) > 1 else ''})")
            ax.fill_between(x / 1e3, mean - std, mean + std, color=line[0].get_color(), alpha=0.2)
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
