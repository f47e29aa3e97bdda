"""Kinematic replay: a clip shown on the humanoid built from its own skeleton, to MP4 or PNG."""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np

from anima.humanoid import build_spec, ground, motion_to_qpos
from anima.motion.motion import Motion
from anima.render import Renderer, add_stage, camera_azimuth, render_frames, write_png, write_video


def replay(motion: Motion, out: str | Path | None, fps: float = 30.0, width: int = 320, height: int = 240,
           png: str | Path | None = None, camera: str = "side", shadows: bool | None = None) -> dict:
    """Render ``motion`` resampled to ``fps`` (``camera``: side, front or track). Returns frame count and
    rendering speed."""
    motion = ground(motion.resample(fps), clearance=0.04)
    spec = build_spec(motion.skeleton)
    add_stage(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    qpos = motion_to_qpos(motion)

    def set_state(t: int) -> None:
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # the tracking camera looks at the subtree center of mass

    renderer = Renderer(model, width, height, azimuth=camera_azimuth(camera, motion.root_pos),
                        follow_heading=camera == "track", shadows=shadows)
    try:
        start = time.perf_counter()
        frames = render_frames(renderer, data, range(motion.num_frames), set_state, label=motion.name)
        count = write_video(out, frames, fps) if out else sum(1 for _ in frames)
        elapsed = time.perf_counter() - start
        if png is not None:
            set_state(motion.num_frames // 2)
            write_png(png, renderer.render(data))
    finally:
        renderer.close()
    return {"frames": count, "seconds": elapsed, "render_fps": count / max(elapsed, 1e-9),
            "height_range": float(np.ptp(qpos[:, 2])), "shadows": renderer.shadows}
