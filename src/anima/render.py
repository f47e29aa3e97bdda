"""Headless offscreen rendering of MuJoCo models to frames, MP4 and PNG.

The GL backend comes from ``MUJOCO_GL``; when unset, ``import anima`` picks EGL, else OSMesa. Costly
effects (shadows, reflections, skybox, MSAA) are off by default: on a CPU rasterizer they cost 5-8x.
Videos are written to a temp file and renamed, so a failed render leaves nothing behind.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path


def gl_backend() -> str:
    """The headless GL backend in use (chosen when ``anima`` is imported, see ``anima._choose_gl_backend``)."""
    return os.environ.get("MUJOCO_GL", "glfw")


class Renderer:
    """Offscreen renderer for one model; ``render(data)`` returns an RGB frame [H, W, 3] uint8.

    The default camera follows ``track_body`` (the root): it looks at the body's subtree center of mass
    from ``distance`` meters, side on. ``camera`` may instead name a camera of the model.
    ``overlays`` are (model, data) pairs whose geoms are drawn into the same scene (for example a
    translucent reference humanoid) without being part of the simulated model.
    """

    def __init__(self, model, width: int = 320, height: int = 240, camera: str | None = None,
                 track_body: int = 1, distance: float = 4.0, elevation: float = -12.0, azimuth: float = 90.0,
                 effects: bool = False):
        import mujoco
        from mujoco.rendering.classic import gl_context

        if gl_context.GLContext is not None and "glfw" in gl_context.GLContext.__module__ and not os.environ.get(
            "DISPLAY"
        ):
            raise RuntimeError("mujoco was imported before anima chose a headless GL backend: set MUJOCO_GL=egl "
                               "(or osmesa), or import anima before mujoco")
        self._mujoco = mujoco
        self.model = model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        if camera is not None:
            self.camera: object = camera
        else:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.distance, cam.elevation, cam.azimuth = distance, elevation, azimuth
            self.camera = cam
        self.track_body = track_body
        flags = self._renderer.scene.flags
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            flags[flag] = effects
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()

    def render(self, data, overlays: Iterable[tuple] = ()) -> np.ndarray:
        """The frame for ``data`` (kinematics must be current: mj_kinematics + mj_comPos, or mj_step)."""
        if isinstance(self.camera, self._mujoco.MjvCamera):
            self.camera.lookat[:] = data.subtree_com[self.track_body]
        self._renderer.update_scene(data, camera=self.camera)
        for model, odata in overlays:
            self._mujoco.mjv_addGeoms(model, odata, self._opt, self._pert,
                                      self._mujoco.mjtCatBit.mjCAT_DYNAMIC, self._renderer.scene)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float) -> int:
    """Encode RGB frames to an H.264 MP4 atomically; returns the number of frames written."""
    import imageio.v2 as imageio

    count = 0
    with atomic_path(path) as tmp:
        writer = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                    ffmpeg_log_level="error", format="FFMPEG")
        try:
            for frame in frames:
                writer.append_data(frame)
                count += 1
        finally:
            writer.close()
        if count == 0:
            raise ValueError("no frames to write")
    return count


def write_png(path: str | Path, frame: np.ndarray) -> None:
    import imageio.v2 as imageio

    with atomic_path(path) as tmp:
        imageio.imwrite(tmp, frame, format="PNG")


def render_frames(renderer: Renderer, data, steps: Iterable[int], set_state: Callable[[int], None],
                  overlays: Iterable[tuple] = ()) -> Iterable[np.ndarray]:
    """Yield one frame per step after ``set_state(step)`` has updated ``data``."""
    overlays = list(overlays)
    for step in steps:
        set_state(step)
        yield renderer.render(data, overlays)
