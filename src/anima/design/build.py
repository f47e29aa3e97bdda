"""Designs to MuJoCo models through ``mujoco.MjSpec`` (no XML templating), and the worlds they live in.

``build_spec(design, world, terrain)`` returns an ``MjSpec`` (world, terrain, body); ``build_model`` compiles
it (a few milliseconds for a 20-node design, see ``benchmarks/design_speed.py``); ``design_xml`` is the MJCF
text (``spec.to_xml()``). ``body_spec(design, world, prefix)`` is the body alone (no floor, lights or slide
joints; every name prefixed), ready for ``MjSpec.attach`` into any other model (``anima design export``).

Body layout (names are ``prefix`` + the node's path code, see :mod:`anima.design.graph`):

- the root body ``n0`` is a sphere of radius ``root_scale * radius`` (m); its root joint depends on the world:
  planar ``xz``: slide x, slide z, hinge y; planar ``xy``: slide x, slide y, hinge z; ``3d``: a free joint
  (an exported body: a free joint or none);
- a non-root node is a body at the end of its parent's bone (the root's "end" is its centre) with a capsule
  from the joint along its bone vector, and hinge(s) at the joint, each within +-``joint_range`` rad and
  driven by a motor of the node's gear (control in [-1, 1]). Every hinge axis is perpendicular to its bone
  (:func:`hinge_axes`), so no motor only spins a capsule about its own axis: planar worlds use the plane
  normal; 3D uses ``lift = bone x z`` (x when the bone is vertical) and ``swing = bone x lift``;
- body geoms collide with the world only (contype 1 / conaffinity 0 against ground conaffinity 1), never
  with each other, so overlapping limbs of a random design never explode.

The root starts with its lowest geom point ``clearance`` above z = 0 (the ground, or the first platform in
``gaps`` worlds).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from anima.design.graph import Design, DesignSpace, _from_table, tilt_axis
from anima.errors import MalformedFileError

Terrain = Callable[[mujoco.MjSpec, "World"], None]


@dataclass(frozen=True)
class World:
    """The physics and terrain a design is dropped into."""

    plane: str = "xz"  # 'xz', 'xy' or '3d' (must match the design space)
    terrain: str = "flat"  # 'flat', 'gaps' or 'none' (swimmer: no contacts at all)
    timestep: float = 0.005  # s
    density: float = 0.0  # fluid density (kg/m^3); 0 = no fluid
    viscosity: float = 0.0  # fluid viscosity (Pa s)
    # 'implicitfast' or 'rk4'. Euler-type integrators let a body with no contacts drift by O(dt) per stroke
    # ("swimming in vacuum": 1.8 m in 10 s at 5 ms), so the swimmer, whose only propulsion must be fluid
    # thrust, uses RK4 (0.04 m); walkers keep implicitfast (4x cheaper), their contacts dominate.
    integrator: str = "implicitfast"
    joint_range: float = 1.05  # rad, each hinge (60 deg)
    damping: float = 0.5  # N m s / rad per hinge
    armature: float = 0.05  # kg m^2 per hinge
    clearance: float = 0.02  # m between the lowest point and the ground at reset
    gap_start: float = 1.0  # m: the first gap begins here (the start platform spans [-3, gap_start])
    gap_width: float = 0.25  # m
    gap_period: float = 1.5  # m: gap + platform
    gap_count: int = 40


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-6 else fallback


def hinge_axes(space: DesignSpace, bone: np.ndarray) -> list[np.ndarray]:
    """Unit hinge axes of a joint whose bone is ``bone`` [3] (m), all perpendicular to the bone: the plane
    normal in planar spaces; in 3D ``lift`` (horizontal, perpendicular to the bone) then ``swing``."""
    lift = tilt_axis(space, bone)
    if space.plane != "3d":
        return [lift]
    swing = _unit(np.cross(_unit(bone, np.array([0.0, 0.0, -1.0])), lift), np.array([0.0, 0.0, 1.0]))
    return [lift, swing]


def node_layout(design: Design) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-pose kinematics: joint positions ``[n, 3]``, bone vectors ``[n, 3]`` and radii ``[n]`` (m),
    relative to the root centre (the root's bone entry is zero and its radius is the sphere's)."""
    s = design.space
    n = design.num_nodes
    start, bones, radii = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    radii[0] = s.root_scale * s.radius(design.attrs[0])
    for i in range(1, n):
        p = design.parent[i]
        start[i] = start[p] + bones[p]
        bones[i] = s.bone_vector(design.attrs[i])
        radii[i] = s.radius(design.attrs[i])
    return start, bones, radii


def lowest_point(design: Design) -> float:
    """The lowest z (m) of any geom in the rest pose, relative to the root centre."""
    start, bones, radii = node_layout(design)
    down = radii[1:, None] * np.array([0.0, 0.0, 1.0])
    ends = np.concatenate([start[1:] - down, start[1:] + bones[1:] - down])
    low = -radii[0]
    return float(min(low, ends[:, 2].min())) if len(ends) else low


def gap_edges(world: World) -> list[tuple[float, float]]:
    """``[(x_start, x_end)]`` (m) of the platforms of a ``gaps`` world, the start platform first."""
    edges = [(-3.0, world.gap_start)]
    x = world.gap_start + world.gap_width
    plat = world.gap_period - world.gap_width
    for _ in range(world.gap_count):
        edges.append((x, x + plat))
        x += world.gap_period
    return edges


def add_terrain(spec: mujoco.MjSpec, world: World) -> None:
    """The built-in terrains (``world.terrain``): a flat floor, platforms over a pit, or none (fluid)."""
    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0, -1, 4], dir=[0, 0.3, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                 diffuse=[0.7, 0.7, 0.7])
    if world.terrain == "none":
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1], pos=[0, 0, -0.3],
                    rgba=[0.2, 0.35, 0.5, 1], contype=0, conaffinity=0)
        return
    if world.terrain == "flat":
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1],
                    rgba=[0.55, 0.55, 0.5, 1], contype=0, conaffinity=1, friction=[1.0, 0.005, 0.0001])
        return
    # gaps: a pit floor 1 m down and platforms (boxes with top at z = 0) separated by gaps
    wb.add_geom(name="pit", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1], pos=[0, 0, -1.0],
                rgba=[0.3, 0.25, 0.2, 1], contype=0, conaffinity=1)
    for k, (a, b) in enumerate(gap_edges(world)):
        wb.add_geom(name=f"platform{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[(b - a) / 2, 1.0, 0.5],
                    pos=[(a + b) / 2, 0, -0.5], rgba=[0.55, 0.55, 0.5, 1] if k % 2 else [0.5, 0.5, 0.55, 1],
                    contype=0, conaffinity=1, friction=[1.0, 0.005, 0.0001])


def _new_spec(world: World) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "design"
    spec.compiler.degree = False
    spec.option.timestep = world.timestep
    spec.option.density = world.density
    spec.option.viscosity = world.viscosity
    spec.option.integrator = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                              "rk4": mujoco.mjtIntegrator.mjINT_RK4}[world.integrator]
    return spec


def _add_root_joints(root: mujoco.MjsBody, plane: str, prefix: str) -> None:
    if plane == "3d":
        root.add_freejoint(name=f"{prefix}root")
        return
    slide2 = [0, 0, 1] if plane == "xz" else [0, 1, 0]
    turn = [0, 1, 0] if plane == "xz" else [0, 0, 1]
    root.add_joint(name=f"{prefix}root_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    root.add_joint(name=f"{prefix}root_2", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=slide2)
    root.add_joint(name=f"{prefix}root_rot", type=mujoco.mjtJoint.mjJNT_HINGE, axis=turn)


def _add_body(spec: mujoco.MjSpec, design: Design, world: World, prefix: str, root_joint: str) -> None:
    """The design's bodies, hinges and motors under ``spec.worldbody``; ``root_joint``: 'world' (the
    world's slides/hinge or free joint), 'free' or 'none'."""
    start, bones, radii = node_layout(design)
    height = 0.0 if world.plane == "xy" else world.clearance - lowest_point(design)
    codes = design.codes()
    contact = {"contype": 0, "conaffinity": 0} if world.terrain == "none" else {"contype": 1, "conaffinity": 0}
    root = spec.worldbody.add_body(name=f"{prefix}n0", pos=[0.0, 0.0, height])
    if root_joint == "world":
        _add_root_joints(root, world.plane, prefix)
    elif root_joint == "free":
        root.add_freejoint(name=f"{prefix}root")
    root.add_geom(name=f"{prefix}g0", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radii[0], 0, 0],
                  rgba=[0.85, 0.45, 0.2, 1], **contact)
    bodies = [root]
    s = design.space
    for i in range(1, design.num_nodes):
        p = design.parent[i]
        body = bodies[p].add_body(name=f"{prefix}n{codes[i]}", pos=(start[i] - start[p]).tolist())
        for k, axis in enumerate(hinge_axes(s, bones[i])):
            jname = f"{prefix}j{codes[i]}_{k}"
            body.add_joint(name=jname, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis.tolist(),
                           range=[-world.joint_range, world.joint_range], damping=world.damping,
                           armature=world.armature)
            spec.add_actuator(name=f"{prefix}m{codes[i]}_{k}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              gear=[s.gear(design.attrs[i]), 0, 0, 0, 0, 0], ctrlrange=[-1.0, 1.0],
                              ctrllimited=1)
        body.add_geom(name=f"{prefix}g{codes[i]}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[0, 0, 0, *bones[i].tolist()], size=[radii[i], 0, 0],
                      rgba=[0.25, 0.5, 0.8, 1], friction=[1.0, 0.005, 0.0001], **contact)
        bodies.append(body)


def build_spec(design: Design, world: World, terrain: Terrain = add_terrain) -> mujoco.MjSpec:
    """The MjSpec of ``design`` in ``world``; ``terrain(spec, world)`` adds the ground (custom envs pass
    their own)."""
    if design.space.plane != world.plane:
        raise ValueError(f"design space plane {design.space.plane!r} != world plane {world.plane!r}")
    spec = _new_spec(world)
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    terrain(spec, world)
    _add_body(spec, design, world, prefix="", root_joint="world")
    return spec


def body_spec(design: Design, world: World, prefix: str = "design_", root_joint: str = "free") -> mujoco.MjSpec:
    """The body alone: no terrain, lights or slide joints, every name starting with ``prefix``; the root gets
    a free joint (``root_joint='free'``) or none (``'none'``, e.g. to weld it to a site of another model).
    Attach it with ``parent.attach(body_spec(...), frame=parent.worldbody.add_frame(pos=...))``."""
    if root_joint not in ("free", "none"):
        raise ValueError(f"root_joint must be 'free' or 'none' (got {root_joint!r})")
    spec = _new_spec(world)
    spec.modelname = f"{prefix}body"
    _add_body(spec, design, world, prefix=prefix, root_joint=root_joint)
    return spec


def build_model(design: Design, world: World, terrain: Terrain = add_terrain) -> mujoco.MjModel:
    """Compile ``design`` in ``world``."""
    return build_spec(design, world, terrain).compile()


def design_xml(design: Design, world: World) -> str:
    """MJCF text of the design in its world (``MjSpec.to_xml``); loads with ``mujoco.MjModel.from_xml_string``."""
    spec = build_spec(design, world)
    spec.compile()
    return spec.to_xml()


def design_from_xml(xml: str, space: DesignSpace, prefix: str = "") -> Design:
    """Read a design back from MJCF written by :func:`design_xml` or :func:`body_spec` (names: ``prefix`` +
    the path codes).

    Bone vectors come from each capsule's centre (the capsule spans joint -> joint + bone, so its centre
    is bone / 2), radii from the geom sizes, gears from the motors; the root radius from the root sphere.
    Raises MalformedFileError when the XML is not such a design.
    """
    try:
        spec = mujoco.MjSpec.from_string(xml)
        root = spec.body(f"{prefix}n0")
    except Exception as exc:  # mujoco raises ValueError for bad XML
        raise MalformedFileError("<xml>", f"not MJCF: {exc}") from exc
    if root is None or not root.geoms:
        raise MalformedFileError("<xml>", f"no root body '{prefix}n0' with a geom: not an anima design")
    base = space.max_children + 1

    def z_of(bone: np.ndarray | None, radius: float, gear: float) -> np.ndarray:
        z = np.zeros(space.attr_dim, np.float32)
        if bone is not None:
            z[: space.bone_dim] = space.normalized_bone(bone)
        z[space.bone_dim] = 2 * (radius - space.radius_min) / (space.radius_max - space.radius_min) - 1
        z[space.bone_dim + 1] = 2 * (gear - space.gear_min) / (space.gear_max - space.gear_min) - 1
        return np.clip(z, -1, 1)

    nodes: dict[int, tuple[int, int, np.ndarray]] = {
        0: (-1, 0, z_of(None, float(root.geoms[0].size[0]) / space.root_scale, space.gear_min))}
    stack = [(root, 0)]
    while stack:
        body, key = stack.pop()
        for child in body.bodies:
            code = int(child.name[len(prefix) + 1:])
            actuator = spec.actuator(f"{prefix}m{code}_0")
            if not child.geoms or actuator is None:
                raise MalformedFileError("<xml>", f"body {child.name} has no capsule or motor")
            geom = child.geoms[0]
            bone = 2.0 * np.asarray(geom.pos, float)
            nodes[code] = (key, code % base, z_of(bone, float(geom.size[0]), float(actuator.gear[0])))
            stack.append((child, code))
    if len(nodes) > 1:  # the root's own (unused) bone: keep the first child's, as edits would inherit it
        nodes[0][2][: space.bone_dim] = 0.0
    return _from_table(space, nodes)
