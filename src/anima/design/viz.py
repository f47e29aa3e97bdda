"""Videos and pictures of designs, and learning curves (never imported by training or evaluation).

- :func:`render_design_episode`: an MP4 of the deterministic controller driving a design;
- :func:`design_picture`: one RGB frame of a design at rest (for docs);
- :func:`learning_curve` / :func:`plot_curves`: episode return against env steps from ``progress.csv``;
  random search is drawn as the best member so far at each cumulative env step (members run one after
  another), as the thesis plots its baselines' best agent.
"""

from __future__ import annotations

import csv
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


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open() as f:
        return [r for r in csv.DictReader(f) if r.get("charts/episode_return") not in (None, "")]


def learning_curve(run_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps[K], episode_return[K])`` of a run (random search: best member so far)."""
    run_dir = Path(run_dir)
    members = sorted(run_dir.glob("member*/progress.csv"), key=lambda p: int(p.parent.name[6:]))
    if not members:
        rows = _rows(run_dir / "progress.csv")
        return (np.array([float(r["env_steps"]) for r in rows]),
                np.array([float(r["charts/episode_return"]) for r in rows]))
    xs, ys, offset, best = [], [], 0.0, -np.inf
    for path in members:
        rows = _rows(path)
        ret = np.array([float(r["charts/episode_return"]) for r in rows])
        smooth = np.array([ret[max(0, i - 2): i + 1].mean() for i in range(len(ret))])
        for r, s in zip(rows, smooth, strict=True):
            xs.append(offset + float(r["env_steps"]))
            ys.append(max(best, s))
        if len(smooth):
            best = max(best, float(smooth[-3:].mean()))
        offset = xs[-1] if xs else offset
    return np.array(xs), np.array(ys)


def plot_curves(runs: dict[str, str | Path], out: str | Path, title: str = "") -> None:
    """One PNG with the learning curve of each labelled run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from anima.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, run in runs.items():
        x, y = learning_curve(run)
        if len(x):
            ax.plot(x / 1e3, y, label=label)
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
