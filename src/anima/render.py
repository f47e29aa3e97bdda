"""Headless offscreen rendering of MuJoCo models to frames, MP4 and PNG: the one renderer every layer uses.

The GL backend comes from ``MUJOCO_GL``; when unset, ``import anima`` picks EGL, else OSMesa. A render-only
model gets a sky gradient and a fine checkered floor from :func:`add_stage`. Shadows cost a second pass
that, on a software rasterizer (llvmpipe, OSMesa), makes a frame take about twice as long or more and
drops below 30 frames/s (docs/results/view.md), so by default they are drawn only on a hardware GL;
``anima replay --png X.png --shadows`` prints the speed.
Videos are written to a temp file and renamed, so a failed render leaves nothing behind.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path

CAMERA_VIEWS = ("side", "front", "track")
SKY_RGB = ((0.52, 0.68, 0.90), (0.93, 0.95, 0.99))  # zenith, horizon
FLOOR_RGB = ((0.46, 0.49, 0.54), (0.33, 0.36, 0.41))
SHADOW_MAP_SIZE = 512  # pixels; as sharp as 4096 at video sizes, and 2x faster on a CPU rasterizer
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "osmesa")
TRACK_SMOOTHING = 0.05  # per frame: the track camera turns with the body's travel over ~20 frames


def gl_backend() -> str:
    """The headless GL backend in use (chosen when ``anima`` is imported, see ``anima._choose_gl_backend``)."""
    return os.environ.get("MUJOCO_GL", "glfw")


def add_camera_flags(parser: argparse.ArgumentParser) -> None:
    """``--camera`` and ``--shadows``, shared by every command that writes a video."""
    parser.add_argument("--camera", choices=CAMERA_VIEWS, default="side",
                        help="side: square to the travel; front: facing the body; track: turns with the body")
    parser.add_argument("--shadows", action=argparse.BooleanOptionalAction, default=None,
                        help="draw shadows (default: only on a hardware GL, where they keep >= 30 frames/s)")


def add_stage(spec) -> None:
    """Dress a render-only ``MjSpec`` built by :mod:`anima.humanoid`: sky gradient, a checkered floor of
    half-meter squares, and a sun that casts shadows (drawn only when the renderer enables them)."""
    import mujoco

    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     width=256, height=256, rgb1=list(SKY_RGB[0]), rgb2=list(SKY_RGB[1]))
    floor = spec.material("grid")
    if floor is not None:
        floor.texuniform = True  # squares of fixed size in meters, however large the plane
        floor.texrepeat = [1.0, 1.0]
        checker = spec.texture(floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB])
        checker.rgb1, checker.rgb2 = list(FLOOR_RGB[0]), list(FLOOR_RGB[1])
    sun = spec.light("sun")
    if sun is not None:
        sun.castshadow = True
    spec.visual.quality.shadowsize = SHADOW_MAP_SIZE


def camera_azimuth(view: str, root_path: np.ndarray) -> float:
    """Initial camera azimuth (degrees) for ``view`` given the root's path [T, >=2] (x, y first).

    side: square to the overall travel direction; front: facing the body as it comes; track: three
    quarters from behind (the :class:`Renderer` then turns it with the body's travel)."""
    if view not in CAMERA_VIEWS:
        raise ValueError(f"camera view {view!r}: choose one of {', '.join(CAMERA_VIEWS)}")
    travel = root_path[-1, :2] - root_path[0, :2]
    heading = float(np.degrees(np.arctan2(travel[1], travel[0]))) if np.linalg.norm(travel) >= 0.3 else 0.0
    return heading + {"side": 90.0, "front": 180.0, "track": 45.0}[view]


class Renderer:
    """Offscreen renderer for one model; ``render(data)`` returns an RGB frame [H, W, 3] uint8.

    The default camera follows ``track_body`` (the root): it looks at the body's subtree center of mass
    from ``distance`` meters at ``azimuth``. With ``follow_heading`` the azimuth also turns with the body's
    smoothed travel direction (the ``track`` view). ``camera`` may instead name a camera of the model.
    ``overlays`` are (model, data) pairs whose geoms are drawn into the same scene (for example a
    translucent reference humanoid) without being part of the simulated model. ``shadows=None`` draws them
    on a hardware GL only (see the module docstring).
    """

    def __init__(self, model, width: int = 320, height: int = 240, camera: str | None = None,
                 track_body: int = 1, distance: float = 4.0, elevation: float = -12.0, azimuth: float = 90.0,
                 follow_heading: bool = False, shadows: bool | None = None):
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
        self._heading_offset = azimuth
        self._heading: np.ndarray | None = None
        self._last_lookat: np.ndarray | None = None
        self.follow_heading = follow_heading
        self.shadows = hardware_gl() if shadows is None else shadows
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = True  # ~10% of a frame; only models with a sky texture show one
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()

    def render(self, data, overlays: Iterable[tuple] = ()) -> np.ndarray:
        """The frame for ``data`` (kinematics must be current: mj_kinematics + mj_comPos, or mj_step)."""
        if isinstance(self.camera, self._mujoco.MjvCamera):
            lookat = data.subtree_com[self.track_body].copy()
            if self.follow_heading:
                self._turn_with_travel(lookat)
            self.camera.lookat[:] = lookat
        self._renderer.update_scene(data, camera=self.camera)
        for model, odata in overlays:
            self._mujoco.mjv_addGeoms(model, odata, self._opt, self._pert,
                                      self._mujoco.mjtCatBit.mjCAT_DYNAMIC, self._renderer.scene)
        return self._renderer.render()

    def _turn_with_travel(self, lookat: np.ndarray) -> None:
        """Low-pass the ground-plane displacement of the tracked body; the camera keeps its starting angle
        to that direction (set by ``azimuth`` relative to the first heading it sees)."""
        if self._last_lookat is not None:
            step = lookat[:2] - self._last_lookat[:2]
            if np.linalg.norm(step) > 1e-4:
                direction = step / np.linalg.norm(step)
                if self._heading is None:
                    self._heading = direction
                    self._heading_offset -= float(np.degrees(np.arctan2(direction[1], direction[0])))
                else:
                    blended = (1 - TRACK_SMOOTHING) * self._heading + TRACK_SMOOTHING * direction
                    self._heading = blended / max(np.linalg.norm(blended), 1e-9)
        self._last_lookat = lookat
        if self._heading is not None:
            self.camera.azimuth = self._heading_offset + float(np.degrees(np.arctan2(self._heading[1],
                                                                                     self._heading[0])))

    def close(self) -> None:
        self._renderer.close()


_HARDWARE_GL: bool | None = None


def hardware_gl() -> bool:
    """Whether the current GL context is a GPU (not a software rasterizer). Asked once per process."""
    global _HARDWARE_GL
    if _HARDWARE_GL is None:
        try:
            from OpenGL import GL

            name = (GL.glGetString(GL.GL_RENDERER) or b"").decode(errors="replace").lower()
        except Exception:  # no current context or no PyOpenGL: assume the cheap path
            name = "unknown software"
        _HARDWARE_GL = gl_backend() != "osmesa" and not any(s in name for s in (*SOFTWARE_GL, "unknown"))
    return _HARDWARE_GL


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` drawn in its top-left corner (white on a dark translucent box)."""
    from PIL import Image, ImageDraw

    size = max(10, frame.shape[0] // 24)
    font = _font(size)
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    left, top, right, bottom = draw.textbbox((size // 2, size // 2), text, font=font)
    pad = size // 4
    draw.rectangle((left - pad, top - pad, right + pad, bottom + pad), fill=(0, 0, 0, 120))
    draw.text((size // 2, size // 2), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


_FONTS: dict[int, object] = {}


def _font(size: int):
    from PIL import ImageFont

    if size not in _FONTS:
        _FONTS[size] = ImageFont.load_default(size=size)
    return _FONTS[size]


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


def render_frames(renderer: Renderer, data, steps: Sequence[int], set_state: Callable[[int], None],
                  overlays: Iterable[tuple] = (), label: str | None = None) -> Iterable[np.ndarray]:
    """Yield one frame per step after ``set_state(step)`` has updated ``data``; with ``label``, each frame
    carries ``"label  frame i/N"`` in its corner."""
    overlays = list(overlays)
    for i, step in enumerate(steps):
        set_state(step)
        frame = renderer.render(data, overlays)
        yield caption(frame, f"{label}  frame {i + 1}/{len(steps)}") if label is not None else frame
