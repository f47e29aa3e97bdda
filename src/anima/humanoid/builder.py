"""Build a MuJoCo humanoid from a :class:`Skeleton` with MjSpec (models as code, no XML templates).

One body per joint, a free root, one hinge per skeleton DoF on the skeleton's own axes (first hinge
outermost, so qpos[7:] equals ``Motion.angles``), capsules along bones with density-based masses,
armature, a ground plane, and position (PD) actuators per hinge: tau = kp (u - q) - kd qdot, clipped to
the group's torque limit. Geoms collide with the ground only, unless ``self_collision`` is set.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from anima.humanoid.gains import HEAD_RADIUS, KD_RATIO, group_of
from anima.motion.skeleton import Skeleton

DENSITY = 1000.0  # kg / m^3
ARMATURE = 0.01  # kg m^2, stabilizes light distal joints (thesis ch. 7)
FLOOR_NAME = "floor"
BODY_RGBA = (0.85, 0.6, 0.45, 1.0)


@dataclass(frozen=True)
class HumanoidConfig:
    timestep: float = field(default=1.0 / 450.0, metadata={"help": "physics step, s"})
    actuators: bool = field(default=True, metadata={"help": "add PD position actuators"})
    self_collision: bool = field(default=False, metadata={"help": "let body parts collide with each other"})
    gain_scale: float = field(default=1.0, metadata={"help": "multiplier on every kp/kd"})
    floor: bool = field(default=True, metadata={"help": "add the ground plane"})
    rgba: tuple[float, float, float, float] = BODY_RGBA


@dataclass
class Humanoid:
    """A compiled humanoid: the spec, the model, and name/index maps between skeleton and MuJoCo."""

    skeleton: Skeleton
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    body_ids: np.ndarray  # [J] MuJoCo body id of each skeleton joint
    kp: np.ndarray  # [D] per hinge
    kd: np.ndarray  # [D]
    torque_limit: np.ndarray  # [D]

    @property
    def num_hinges(self) -> int:
        return self.skeleton.num_dofs

    def body_id(self, joint_name: str) -> int:
        return int(self.body_ids[self.skeleton.index(joint_name)])


def _bone_geom(body: mujoco.MjsBody, name: str, bone_end: np.ndarray, radius: float, cfg: HumanoidConfig,
               contype: int, torso: bool) -> None:
    length = float(np.linalg.norm(bone_end))
    geom = body.add_geom(name=f"{name}_geom")
    if length < 1e-3 or "head" in name.lower():
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        r = HEAD_RADIUS if "head" in name.lower() else radius
        geom.size = [r, 0.0, 0.0]
        geom.pos = 0.5 * bone_end if "head" in name.lower() else np.zeros(3)
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        # limbs stay slimmer than their length; short spine bones keep the torso's full girth
        r = radius if torso else min(radius, 0.45 * length)
        geom.fromto = np.concatenate([np.zeros(3), bone_end])
        geom.size = [r, 0.0, 0.0]
    geom.density = DENSITY
    geom.rgba = cfg.rgba
    geom.contype = contype
    geom.conaffinity = 1 if cfg.self_collision else 0
    geom.condim = 3


def _root_geom(body: mujoco.MjsBody, skeleton: Skeleton, cfg: HumanoidConfig, contype: int, prefix: str) -> None:
    kids = [j.offset for j in skeleton.joints if j.parent == 0]
    far = [o for o in kids if np.linalg.norm(o) > 1e-3]
    geom = body.add_geom(name=prefix + "root_geom")
    if len(far) >= 2:
        dists = [(np.linalg.norm(a - b), i, k) for i, a in enumerate(far) for k, b in enumerate(far) if i < k]
        _, i, k = max(dists)
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        geom.fromto = np.concatenate([far[i], far[k]])
        geom.size = [0.09, 0.0, 0.0]
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [0.1, 0.0, 0.0]
    geom.density = DENSITY
    geom.rgba = cfg.rgba
    geom.contype = contype
    geom.conaffinity = 1 if cfg.self_collision else 0


def _add_scene(spec: mujoco.MjSpec, cfg: HumanoidConfig) -> None:
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.quality.offsamples = 0  # no MSAA: several times faster offscreen on CPU
    spec.visual.quality.shadowsize = 0
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=64, height=64,
                           rgb1=[0.32, 0.36, 0.42], rgb2=[0.24, 0.27, 0.32])
    mat = spec.add_material(name="grid", texrepeat=[1, 1], reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    light = spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0.3, 0.3, -1])
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.castshadow = False
    light.diffuse = [0.6, 0.6, 0.6]
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    if cfg.floor:
        floor = spec.worldbody.add_geom(name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                        size=[50.0, 50.0, 0.1], material="grid")
        floor.contype = 0
        floor.conaffinity = 1
        floor.condim = 3


def build_spec(skeleton: Skeleton, cfg: HumanoidConfig = HumanoidConfig(), prefix: str = "",
               spec: mujoco.MjSpec | None = None) -> mujoco.MjSpec:
    """The humanoid as an MjSpec (not compiled). ``prefix`` names every element, so several humanoids
    (e.g. a simulated one and its reference ghost) can share one model."""
    if skeleton.depth_first_order() != list(range(skeleton.num_joints)):
        # MuJoCo orders qpos depth-first; any other order would silently scramble angles -> qpos
        raise ValueError(f"skeleton {skeleton.name!r} is not in depth-first order; use Motion.depth_first()")
    own_scene = spec is None
    spec = spec or mujoco.MjSpec()
    if own_scene:
        spec.modelname = skeleton.name
        _add_scene(spec, cfg)
    contype = 1
    bodies: list[mujoco.MjsBody] = []
    for i, joint in enumerate(skeleton.joints):
        parent = spec.worldbody if joint.parent < 0 else bodies[joint.parent]
        body = parent.add_body(name=prefix + joint.name, pos=joint.offset, quat=joint.rest_quat)
        bodies.append(body)
        if i == 0:
            body.add_freejoint(name=prefix + "root")
            _root_geom(body, skeleton, cfg, contype, prefix)
            continue
        group = group_of(joint.name)
        for axis, (lo, hi) in zip(joint.dof_axes, joint.limits, strict=True):
            hinge = body.add_joint(name=f"{prefix}{joint.name}_{axis}", type=mujoco.mjtJoint.mjJNT_HINGE,
                                   axis={"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis])
            hinge.armature = ARMATURE
            hinge.range = [lo, hi]
            hinge.limited = mujoco.mjtLimited.mjLIMITED_FALSE  # mocap exceeds ASF limits; PD + ranges for actions
        _bone_geom(body, prefix + joint.name, joint.bone_end, group.radius, cfg, contype, group.name == "upperback")
    if cfg.actuators:
        for joint in skeleton.joints[1:]:
            group = group_of(joint.name)
            for axis in joint.dof_axes:
                name = f"{prefix}{joint.name}_{axis}"
                act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
                kp = group.kp * cfg.gain_scale
                act.set_to_position(kp=kp, kv=KD_RATIO * kp)
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-group.torque_limit, group.torque_limit]
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec


def scale_segments(skeleton: Skeleton, scales: Mapping[str, float]) -> Skeleton:
    """``skeleton`` with the segment of each body named in ``scales`` scaled by its factor: the body's bone
    (``bone_end``, where its capsule ends) and the offsets of its children, so the body's geometry scales as
    one piece and everything below it moves rigidly. Bodies not named keep their size; every factor 1 (or
    an empty mapping) gives the same skeleton, all bodies by one factor ``Skeleton.scaled``. The builder
    then builds the scaled body as any other: capsules (hence masses, at the same density and radius) follow
    the bone lengths. A transform of the skeleton rather than a builder flag, so that everything that poses
    the skeleton (IK, reference motions, the simulation's env) sees the same proportions."""
    unknown = sorted(set(scales) - set(skeleton.names))
    if unknown:
        raise KeyError(f"scale_segments: no body {unknown} in skeleton {skeleton.name!r}")
    if any(f <= 0 for f in scales.values()):
        raise ValueError(f"scale_segments: factors must be > 0, got {dict(scales)}")
    joints = []
    for joint in skeleton.joints:
        own = scales.get(joint.name, 1.0)
        parent = scales.get(skeleton.joints[joint.parent].name, 1.0) if joint.parent >= 0 else 1.0
        joints.append(replace(joint, offset=joint.offset * parent, bone_end=joint.bone_end * own))
    return Skeleton(tuple(joints), name=skeleton.name)


def segment_lengths(skeleton: Skeleton) -> dict[str, float]:
    """Each body's bone length (m): the length of its ``bone_end``, the axis of its capsule."""
    return {j.name: float(np.linalg.norm(j.bone_end)) for j in skeleton.joints}


def build_humanoid(skeleton: Skeleton, cfg: HumanoidConfig = HumanoidConfig()) -> Humanoid:
    """Compile the humanoid for ``skeleton``."""
    spec = build_spec(skeleton, cfg)
    model = spec.compile()
    body_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in skeleton.names])
    groups = [group_of(j.name) for j in skeleton.joints for _ in j.dof_axes]
    kp = np.array([g.kp * cfg.gain_scale for g in groups])
    return Humanoid(skeleton, spec, model, body_ids, kp, KD_RATIO * kp,
                    np.array([g.torque_limit for g in groups]))
