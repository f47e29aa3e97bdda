"""Kinematic replay: a clip shown on the humanoid built from its own skeleton, to MP4 or PNG."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from anima.humanoid import build_humanoid, ground, motion_to_qpos
from anima.motion.motion import Motion
from anima.render import Renderer, render_frames, write_png, write_video


def side_view_azimuth(root_pos: np.ndarray) -> float:
    """Camera azimuth (degrees) looking at the clip's overall travel direction from its left side."""
    travel = root_pos[-1, :2] - root_pos[0, :2]
    if np.linalg.norm(travel) < 0.3:
        return 90.0
    return float(np.degrees(np.arctan2(travel[1], travel[0]))) + 90.0


def replay(motion: Motion, out: str | Path, fps: float = 30.0, width: int = 320, height: int = 240,
           png: str | Path | None = None) -> dict:
    """Render ``motion`` resampled to ``fps``. Returns frame count and rendering speed."""
    import time

    motion = ground(motion.resample(fps), clearance=0.04)
    humanoid = build_humanoid(motion.skeleton)
    model = humanoid.model
    data = mujoco.MjData(model)
    qpos = motion_to_qpos(motion)

    def set_state(t: int) -> None:
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # the tracking camera looks at the subtree center of mass

    renderer = Renderer(model, width, height, azimuth=side_view_azimuth(motion.root_pos))
    try:
        start = time.perf_counter()
        frames = render_frames(renderer, data, range(motion.num_frames), set_state)
        count = write_video(out, frames, fps) if out else sum(1 for _ in frames)
        elapsed = time.perf_counter() - start
        if png is not None:
            set_state(motion.num_frames // 2)
            write_png(png, renderer.render(data))
    finally:
        renderer.close()
    return {"frames": count, "seconds": elapsed, "render_fps": count / max(elapsed, 1e-9),
            "height_range": float(np.ptp(qpos[:, 2]))}
