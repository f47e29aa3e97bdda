"""The virtual world of ``anima ego``: a scene per sequence, the cmu08 humanoid replaying mocap, a head camera.

Scene (:func:`build_world`): the render stage of :func:`anima.render.add_stage` (sky gradient, checkered floor
of half-meter squares, sun), plus a few textured boxes and walls placed from a seed around the path the
humanoid walks, never on it (at least :data:`PROP_CLEARANCE` m from every root position). Props are drawn
only (no collision): the humanoid replays its clip kinematically, ``qpos`` straight from the retargeted clip,
then ``mj_kinematics`` + ``mj_comPos`` + ``mj_camlight`` place every body and the camera.

Head camera (:data:`HEAD_CAMERA`), rigidly attached to the ``head`` body of cmu08 (whose frame has +Z the
facing direction and +Y up along the neck, the CMU skeleton's axes):

- position in the head frame ``(0, 0.06, 0.11)`` m: 6 cm up the neck axis, 1 cm in front of the head sphere
  (radius 0.1 m), so the head itself is never in view;
- orientation: the optical axis is the head's facing direction (+Z) pitched down by 30 degrees about the
  head's +X axis, image up is the head's +Y pitched the same way (a chest-high view of the ground ahead,
  like the thesis's head-mounted GoPro); a MuJoCo camera looks along its own -Z with +Y up;
- intrinsics: square images of ``size`` pixels (64 by default, 64-128 supported), vertical field of view
  ``fovy`` = 90 degrees, so the focal length is ``f = size / 2 / tan(fovy / 2)`` pixels (32 px at 64 px),
  the principal point at the image center, no distortion. A real head-camera video fed to ``anima ego run``
  has to match these (same size, 30 fps).

Long takes (:func:`chain_clips`): consecutive clips are joined into one unsegmented take. Each next clip is
turned about Z and shifted so that its first frame starts at the heading and ground position of the
previous clip's frame ``-blend``; the ``blend`` overlapping frames are cross-faded (positions and hinge
angles linearly, the root orientation by slerp), so the seam has no jump.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from anima.humanoid import build_spec, ground, load_preset, motion_to_qpos
from anima.humanoid.builder import HumanoidConfig
from anima.motion.motion import Motion
from anima.motion.rotations import (
    heading_angle,
    quat_from_axis_angle,
    quat_mul,
    quat_rotate,
    slerp,
)
from anima.render import add_stage

HUMANOID = "cmu08"
HEAD_BODY = "head"
CAMERA_NAME = "head_camera"
PROP_CLEARANCE = 0.9  # m between a prop's footprint and any root position: the wearer never walks into one
GROUND_CLEARANCE = 0.04  # m, the lowest joint center above the floor (as ``anima replay``)
Z_AXIS = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class HeadCamera:
    """Where the head camera sits on the head body and what it sees (see the module docstring)."""

    position: tuple[float, float, float] = (0.0, 0.06, 0.11)  # m, head-body frame
    pitch_down_deg: float = 30.0
    fovy_deg: float = 90.0

    def quat(self) -> np.ndarray:
        """The camera's orientation in the head frame (wxyz): -Z_cam along the pitched head +Z."""
        flip = np.array([0.0, 0.0, 1.0, 0.0])  # 180 deg about Y: camera -Z = head +Z, camera +Y = head +Y
        pitch = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(self.pitch_down_deg))
        return quat_mul(pitch, flip)  # about head +X, positive turns +Z towards -Y: down

    def focal_px(self, size: int) -> float:
        return size / 2.0 / np.tan(np.deg2rad(self.fovy_deg) / 2.0)


HEAD_CAMERA = HeadCamera()


# ------------------------------------------------------------------------------------------------ takes
def _yaw_aligned(qpos: np.ndarray, yaw: float, start_xy: np.ndarray, anchor_xy: np.ndarray) -> np.ndarray:
    """``qpos`` turned by ``yaw`` about Z around ``start_xy`` and moved so that point lands at ``anchor_xy``."""
    out = qpos.copy()
    turn = quat_from_axis_angle(Z_AXIS, np.array(yaw))
    offset = np.concatenate([qpos[:, :2] - start_xy, np.zeros((len(qpos), 1))], axis=1)
    out[:, :2] = quat_rotate(np.broadcast_to(turn, (len(qpos), 4)), offset)[:, :2] + anchor_xy
    out[:, 3:7] = quat_mul(np.broadcast_to(turn, (len(qpos), 4)), qpos[:, 3:7])
    return out


def chain_clips(clips: list[np.ndarray], blend: int = 10) -> tuple[np.ndarray, list[int]]:
    """Join qpos clips ``[T_i, 7 + D]`` into one take; returns the take and the frame where each clip starts.

    See the module docstring; ``blend`` shrinks to half of the shorter clip at a seam where needed.
    """
    take = clips[0].copy()
    starts = [0]
    for clip in clips[1:]:
        b = max(1, min(blend, len(take) // 2, len(clip) // 2))
        anchor = take[-b]
        yaw = float(heading_angle(anchor[3:7]) - heading_angle(clip[0, 3:7]))
        aligned = _yaw_aligned(clip, yaw, clip[0, :2], anchor[:2])
        w = (np.arange(1, b + 1) / (b + 1))[:, None]
        head, tail = take[-b:], aligned[:b]
        mixed = (1 - w) * head + w * tail
        mixed[:, 3:7] = slerp(head[:, 3:7], tail[:, 3:7], w[:, 0])
        starts.append(len(take) - b)
        take = np.concatenate([take[:-b], mixed, aligned[b:]])
    return take, starts


def clip_qpos(motion: Motion) -> np.ndarray:
    """A retargeted cmu08 clip as qpos ``[T, 7 + D]``, grounded like ``anima replay``."""
    return motion_to_qpos(ground(motion, clearance=GROUND_CLEARANCE))


# ------------------------------------------------------------------------------------------------ scene
def _add_prop(spec: mujoco.MjSpec, name: str, rng: np.random.Generator, xy: np.ndarray, half: np.ndarray,
              yaw: float) -> None:
    rgb1, rgb2 = rng.uniform(0.1, 0.95, 3), rng.uniform(0.1, 0.95, 3)
    builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER if rng.random() < 0.6 else mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=builtin, width=32,
                     height=32, rgb1=list(rgb1), rgb2=list(rgb2))
    material = spec.add_material(name=f"{name}_mat", texrepeat=[float(rng.integers(1, 4))] * 2)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_tex"
    geom = spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                                   pos=[float(xy[0]), float(xy[1]), float(half[2])], material=f"{name}_mat",
                                   quat=list(quat_from_axis_angle(Z_AXIS, np.array(yaw))))
    geom.contype = 0
    geom.conaffinity = 0


def _prop_shapes(rng: np.random.Generator, boxes: int, walls: int) -> list[np.ndarray]:
    """Half sizes (x, y, z) in m: walls are long and thin, boxes are crates and pillars."""
    shapes = [np.array([rng.uniform(1.5, 3.0), 0.1, rng.uniform(0.8, 1.4)]) for _ in range(walls)]
    shapes += [rng.uniform([0.2, 0.2, 0.2], [0.6, 0.6, 0.9]) for _ in range(boxes)]
    return shapes


def add_props(spec: mujoco.MjSpec, path_xy: np.ndarray, rng: np.random.Generator, boxes: int = 5,
              walls: int = 2, margin: float = 4.0, tries: int = 200) -> int:
    """Place ``walls`` walls and ``boxes`` boxes within ``margin`` m of the path ``[T, 2]``, each at least
    :data:`PROP_CLEARANCE` m from it; returns how many found a place within ``tries`` draws."""
    lo, hi = path_xy.min(0) - margin, path_xy.max(0) + margin
    placed = 0
    for i, half in enumerate(_prop_shapes(rng, boxes, walls)):
        reach = float(np.linalg.norm(half[:2])) + PROP_CLEARANCE  # the footprint's circumscribed circle
        for _ in range(tries):
            xy = rng.uniform(lo, hi)
            if np.min(np.linalg.norm(path_xy - xy, axis=1)) >= reach:
                _add_prop(spec, f"prop{i}", rng, xy, half, float(rng.uniform(0, np.pi)))
                placed += 1
                break
    return placed


def build_world(path_xy: np.ndarray, rng: np.random.Generator, size: int, camera: HeadCamera = HEAD_CAMERA,
                boxes: int = 5, walls: int = 2) -> mujoco.MjModel:
    """The cmu08 humanoid (render only: no actuators) with the head camera, the stage and seeded props."""
    spec = build_spec(load_preset(HUMANOID), HumanoidConfig(actuators=False))
    add_stage(spec)
    spec.body(HEAD_BODY).add_camera(name=CAMERA_NAME, pos=list(camera.position), quat=list(camera.quat()),
                                    fovy=camera.fovy_deg)
    add_props(spec, path_xy, rng, boxes=boxes, walls=walls)
    spec.visual.global_.offwidth = max(size, 64)
    spec.visual.global_.offheight = max(size, 64)
    return spec.compile()


@dataclass
class HeadCamRenderer:
    """Renders head-camera frames of one world; ``pose(qpos)`` places the body, ``frame()`` renders it."""

    model: mujoco.MjModel
    size: int
    data: mujoco.MjData = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        self.data = mujoco.MjData(self.model)
        self._renderer = mujoco.Renderer(self.model, height=self.size, width=self.size)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False  # twice the cost on a CPU rasterizer (anima.render)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = True
        self.head_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, HEAD_BODY)
        self.camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)

    def pose(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)  # camera poses are set here, not in mj_kinematics

    def frame(self) -> np.ndarray:
        """The RGB head-camera image ``[size, size, 3]`` uint8 of the current pose."""
        self._renderer.update_scene(self.data, camera=self.camera_id)
        return self._renderer.render()

    def head_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and orientation (wxyz) of the head body."""
        return self.data.xpos[self.head_id].copy(), self.data.xquat[self.head_id].copy()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and orientation (wxyz; looks along its -Z, +Y up) of the head camera."""
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.data.cam_xmat[self.camera_id])
        return self.data.cam_xpos[self.camera_id].copy(), quat

    def close(self) -> None:
        self._renderer.close()
