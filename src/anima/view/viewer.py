"""The browser viewer: precomputed layers of frames, played, scrubbed and toggled from a viser page.

A layer is either rigid :class:`Bodies` (MuJoCo geoms as meshes, one pose per geom and frame) or
:class:`Segments` (line segments or arrows per frame: bones, paths, residual forces). A layer of one frame
is static; a layer with ``start`` appears at that frame and is hidden after its last one. The page has
play/pause, a frame slider, a speed choice and one visibility toggle per layer; orbiting the camera is
viser's own (drag, scroll).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

SPEEDS = ("0.25", "0.5", "1", "2")


@dataclass
class Bodies:
    """Rigid shapes: ``meshes[g]`` = (vertices [V, 3], faces [F, 3]) in the shape's frame; ``poses`` [T, G, 7]
    = position and quaternion (w, x, y, z) per frame and shape."""

    name: str
    meshes: list[tuple[np.ndarray, np.ndarray]]
    colors: np.ndarray  # [G, 3] uint8
    poses: np.ndarray
    opacity: float = 1.0
    start: int = 0  # first frame of the scene it appears in

    @property
    def frames(self) -> int:
        return len(self.poses)


@dataclass
class Segments:
    """Line segments [T, S, 2, 3] per frame; ``arrows`` draws each as an arrow from its first point.
    ``color`` is one RGB for all, or [S, 3] uint8, one per segment."""

    name: str
    points: np.ndarray
    color: tuple[int, int, int] | np.ndarray
    thickness: float = 0.02
    arrows: bool = False
    visible: bool = True
    start: int = 0

    @property
    def frames(self) -> int:
        return len(self.points)


Layer = Bodies | Segments


@dataclass
class Scene:
    """What the viewer shows: layers, their frame rate, a title, and where the camera starts."""

    title: str
    layers: list[Layer]
    fps: float
    look_at: np.ndarray = field(default_factory=lambda: np.zeros(3))
    camera_offset: np.ndarray = field(default_factory=lambda: np.array([0.0, -4.0, 1.5]))

    @property
    def frames(self) -> int:
        return max(layer.start + layer.frames for layer in self.layers)


class Viewer:
    """Serve ``scene`` at http://host:port (viser); ``run()`` plays it until ``stop()``."""

    def __init__(self, scene: Scene, host: str = "127.0.0.1", port: int = 8080):
        import viser

        self.scene = scene
        self.server = viser.ViserServer(host=host, port=port, label=scene.title, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/ground", width=40.0, height=40.0, plane="xy", cell_size=0.5,
                                   section_size=1.0, position=(float(scene.look_at[0]), float(scene.look_at[1]), 0.0))
        self.server.initial_camera.look_at = tuple(float(v) for v in scene.look_at)
        self.server.initial_camera.position = tuple(float(v) for v in scene.look_at + scene.camera_offset)
        self._handles = [self._add_layer(layer) for layer in scene.layers]
        self._visible = [getattr(layer, "visible", True) for layer in scene.layers]
        self.current_frame = 0
        self._stop = threading.Event()
        self._frame = 0.0
        self._build_gui()
        self.show(0)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def _add_layer(self, layer: Layer) -> list:
        scene = self.server.scene
        if isinstance(layer, Bodies):
            return [scene.add_mesh_simple(f"/{layer.name}/{g}", vertices.astype(np.float32), faces.astype(np.uint32),
                                          color=tuple(int(c) for c in layer.colors[g]), opacity=layer.opacity
                                          if layer.opacity < 1 else None)
                    for g, (vertices, faces) in enumerate(layer.meshes)]
        colors = np.asarray(layer.color, dtype=np.uint8)
        if layer.arrows:
            return [scene.add_arrows(f"/{layer.name}", layer.points[0].astype(np.float32), colors=colors,
                                     shaft_radius=layer.thickness, head_radius=2.5 * layer.thickness,
                                     head_length=5 * layer.thickness, visible=layer.visible)]
        if colors.ndim == 2:  # one colour per segment -> per segment end
            colors = np.repeat(colors[:, None], 2, axis=1)
        return [scene.add_line_segments(f"/{layer.name}", layer.points[0].astype(np.float32), colors=colors,
                                        thickness=layer.thickness, visible=layer.visible)]

    def pause(self) -> None:
        self._playing.value = False

    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.add_markdown(f"**{self.scene.title}**")
        self._playing = gui.add_checkbox("play", initial_value=True)
        self._slider = gui.add_slider("frame", min=0, max=max(self.scene.frames - 1, 1), step=1, initial_value=0)
        self._speed = gui.add_dropdown("speed", options=SPEEDS, initial_value="1")

        @self._slider.on_update
        def _(_event) -> None:
            if int(self._frame) != int(self._slider.value):  # moved by the user: jump there
                self._frame = float(self._slider.value)
                self.show(int(self._slider.value))

        self._toggles = []
        with gui.add_folder("show"):
            for layer in self.scene.layers:
                toggle = gui.add_checkbox(layer.name, initial_value=getattr(layer, "visible", True))
                toggle.on_update(lambda _event: self.show(int(self._frame)))
                self._toggles.append(toggle)

    def show(self, frame: int) -> None:
        """Put every layer at ``frame``: hidden when toggled off or outside its frames, static layers as is."""
        self.current_frame = frame
        with self.server.atomic():
            for i, (layer, handles) in enumerate(zip(self.scene.layers, self._handles, strict=True)):
                t = frame - layer.start
                visible = self._toggles[i].value and (layer.frames == 1 or 0 <= t < layer.frames)
                if visible != self._visible[i]:  # only changes go over the wire
                    for handle in handles:
                        handle.visible = visible
                    self._visible[i] = visible
                if not visible or layer.frames == 1:
                    continue
                if isinstance(layer, Bodies):
                    for handle, pose in zip(handles, layer.poses[t], strict=True):
                        handle.position, handle.wxyz = pose[:3], pose[3:]
                else:
                    handles[0].points = layer.points[t].astype(np.float32)

    def step(self, seconds: float) -> None:
        """Advance playback by ``seconds`` of clip time (at the chosen speed), looping at the end."""
        if not self._playing.value:
            return
        self.seek((self._frame + seconds * self.scene.fps * float(self._speed.value)) % self.scene.frames)

    def seek(self, frame: float) -> None:
        """Go to ``frame`` (fractions kept for smooth slow playback), as the slider would."""
        self._frame = float(frame)
        self.show(int(frame))
        self._slider.value = int(frame)

    def run(self) -> None:
        """Play until :meth:`stop` (or Ctrl-C)."""
        last = time.perf_counter()
        while not self._stop.is_set():
            time.sleep(1.0 / self.scene.fps)
            now = time.perf_counter()
            self.step(now - last)
            last = now

    def stop(self) -> None:
        self._stop.set()
        self.server.stop()

