"""The design environments and their registry: one env class, four registry entries, custom envs.

Every episode has three stages (Transform2Act, thesis ch. 3), flagged in every observation:

1. ``SKELETON`` for ``skeleton_steps`` (N_s = 5) steps: the action is one edit per node
   (:data:`~anima.design.graph.NO_CHANGE` / ``ADD_JOINT`` / ``DEL_JOINT``), reward 0;
2. ``ATTRIBUTE`` for ``attribute_steps`` (N_z = 1) steps: the action is a change ``[n, A]`` of every node's
   normalised attributes, reward 0; after the last one the design is compiled into a MuJoCo model;
3. ``EXECUTION`` until termination or ``max_exec_steps``: the action is ``[n - 1, hinges]`` motor controls in
   [-1, 1] (one row per non-root joint, node order), the reward is the env's.

Observations are dicts (a structured policy batches them, see ``anima.rl``):
``stage`` (int), ``x`` float32 ``[n, D]`` design features (normalised attributes, one-hot depth, is-root,
can-add, can-delete, child fraction), ``parent`` int64 ``[n]``, ``code`` int64 ``[n]`` (path codes),
``mask`` bool ``[n, 3]`` (valid skeleton edits) and ``sim`` float32 ``[n, S]`` (zeros outside execution):
the root row holds ``ROOT_FEATURES`` = height, orientation (planar: 0, sin, cos, 0 of the root angle; 3D:
quaternion wxyz), linear velocity (3) and angular velocity (3), world frame, all read from the root body
(:class:`BodyProbe`, so an exported body attached elsewhere is observed the same way); the other rows their
hinge angles and velocities (clipped to +-10 rad/s) in the last ``2 * 2`` columns.

``fixed_design`` (random graph search, or evaluating a final design) skips the transform stages: episodes
start in execution with that design, whose model is compiled once per env (reset with ``mj_resetData``).

The method's envs (digest §3 l; reward terms and bounds as the authors' code documents them, lengths scaled
to these bodies; ``docs/results/design.md`` has the same table):

- ``locomotion-2d``: planar x-z, flat. D_0: a torso on one 0.4 m leg (a pole). Reward dx/dt + 1.0 alive
  - 1e-4 mean(u^2). Ends when the root z leaves [0.2, 2.0] m or the root angle exceeds 20 deg.
- ``locomotion-3d``: 3D, flat, free root. D_0: a torso on three two-segment legs. Reward dx/dt
  - 1e-4 mean(u^2). Ends when the root z leaves [0.15, 2.0] m or the root tilts more than 60 deg.
- ``swimmer``: planar x-y in a fluid (density 4000, viscosity 0.1), no contacts, RK4. D_0: a torso and a
  two-segment tail. Reward dx/dt - 1e-4 mean(u^2). No termination.
- ``gap-crosser``: planar x-z, 1.25 m platforms with 0.25 m gaps from x = 1 m, a pit 1 m down. D_0 as 2D.
  Reward dx/dt + 0.1 alive - 1e-4 mean(u^2). Ends as 2D (z measured from the platform tops).

All: timestep 5 ms, ``frame_skip`` 4 (50 Hz control), ``max_exec_steps`` 1000 (20 s; configurable).
Every MuJoCo warning is checked after each control step: any new warning (bad qpos/qvel/qacc, which make
MuJoCo reset the state, and the others), a non-finite state or |qvel| > 1e3 ends the episode with reward 0
and ``info['sim_unstable']`` (the warning's name in ``info['mujoco_warning']``).

Custom envs: ``get_spec("my_module:make_env")`` imports ``my_module`` (from the working directory or
``PYTHONPATH``) and calls ``make_env()``, which returns an :class:`EnvSpec`; its ``reward``, ``terminate``
and ``terrain`` hooks replace the defaults (:func:`forward_reward`, :func:`height_angle_termination`,
:func:`anima.design.build.add_terrain`). Every command that takes ``--env`` accepts such a name.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from anima.design.build import Terrain, World, add_terrain, build_model
from anima.design.graph import Design, DesignSpace, make_design
from anima.errors import ConfigError

SKELETON, ATTRIBUTE, EXECUTION = 0, 1, 2
STAGES = ("skeleton", "attribute", "execution")
ROOT_FEATURES = 11  # height, orientation (4), linear velocity (3), angular velocity (3)
JOINT_FEATURES = 4  # up to 2 hinge angles, then up to 2 hinge velocities
MAX_QVEL = 1e3  # rad/s or m/s: beyond this the simulation has blown up


@dataclass(frozen=True)
class StepState:
    """What the reward and termination hooks see after one control step."""

    model: mujoco.MjModel
    data: mujoco.MjData
    x_before: float  # root x (m) before the step
    x_after: float  # root x (m) after it
    dt: float  # s per control step
    height: float  # root z (m)
    angle: float  # rad: root rotation about the plane normal (planar) or tilt from vertical (3D)
    ctrl: np.ndarray  # the controls applied, [nu] in [-1, 1]
    t: int  # execution steps so far, this one included


def forward_reward(spec: EnvSpec, s: StepState) -> dict[str, float]:
    """The method's reward terms: forward speed dx/dt (m/s), the alive bonus, minus the control cost
    ``ctrl_cost * mean(u^2)``."""
    ctrl = spec.ctrl_cost * float(np.mean(s.ctrl**2)) if s.ctrl.size else 0.0
    return {"forward": (s.x_after - s.x_before) / s.dt, "alive": spec.alive_bonus, "ctrl": -ctrl}


def height_angle_termination(spec: EnvSpec, s: StepState) -> bool:
    """True when the root height leaves ``[min_height, max_height]`` or ``|angle| > max_angle``."""
    return not (spec.min_height < s.height < spec.max_height) or abs(s.angle) > spec.max_angle


@dataclass(frozen=True)
class EnvSpec:
    """One design env: its design space, world, initial design, reward, termination and terrain."""

    name: str
    space: DesignSpace
    world: World
    initial: Callable[[DesignSpace], Design]
    alive_bonus: float = 0.0
    ctrl_cost: float = 1e-4
    min_height: float = -math.inf  # m, root z
    max_height: float = math.inf
    max_angle: float = math.inf  # rad
    frame_skip: int = 4
    max_exec_steps: int = 1000
    reward: Callable[[EnvSpec, StepState], dict[str, float]] = forward_reward
    terminate: Callable[[EnvSpec, StepState], bool] = height_angle_termination
    terrain: Terrain = add_terrain
    doc: str = ""

    @property
    def sim_dim(self) -> int:
        return ROOT_FEATURES + JOINT_FEATURES  # room for 2 hinges so every env has the same width

    @property
    def design_dim(self) -> int:
        return self.space.attr_dim + self.space.max_depth + 4

    @property
    def control_dt(self) -> float:
        return self.frame_skip * self.world.timestep


def _pole(space: DesignSpace) -> Design:
    """The method's hopper start: a torso on one straight leg, which topples without control."""
    return make_design(space, [(0, [0.0, 0.0, -0.4])], root_radius=0.1, radius=0.05, gear=80)


def _tripod(space: DesignSpace) -> Design:
    limbs: list[tuple[int, list[float]]] = []
    for k in range(3):
        a = 2 * np.pi * k / 3
        limbs.append((0, [0.25 * np.cos(a), 0.25 * np.sin(a), 0.0]))
    for k in range(3):
        limbs.append((k + 1, [0.0, 0.0, -0.3]))
    return make_design(space, limbs, root_radius=0.1, radius=0.05, gear=80)


def _tail(space: DesignSpace) -> Design:
    return make_design(space, [(0, [-0.3, 0, 0]), (1, [-0.3, 0, 0])], root_radius=0.1, radius=0.05, gear=60)


_PLANAR = DesignSpace(plane="xz", max_depth=4, max_children=3, max_nodes=20)
_WALKER = {"min_height": 0.2, "max_height": 2.0, "max_angle": math.radians(20)}
REGISTRY: dict[str, EnvSpec] = {
    "locomotion-2d": EnvSpec("locomotion-2d", _PLANAR, World(plane="xz"), _pole, alive_bonus=1.0, **_WALKER,
                             doc="planar walker on flat ground, reward forward speed"),
    "locomotion-3d": EnvSpec("locomotion-3d", DesignSpace(plane="3d", max_depth=4, max_children=3, max_nodes=20),
                             World(plane="3d"), _tripod, min_height=0.15, max_height=2.0,
                             max_angle=math.radians(60), doc="3D walker on flat ground, reward speed along +x"),
    "swimmer": EnvSpec("swimmer", DesignSpace(plane="xy", max_depth=4, max_children=3, max_nodes=20),
                       World(plane="xy", terrain="none", density=4000.0, viscosity=0.1, integrator="rk4"), _tail,
                       doc="planar swimmer in viscous fluid, reward speed along +x"),
    "gap-crosser": EnvSpec("gap-crosser", _PLANAR, World(plane="xz", terrain="gaps"), _pole, alive_bonus=0.1,
                           **_WALKER, doc="planar walker over periodic gaps, reward forward speed"),
}
_CUSTOM: dict[str, EnvSpec] = {}


def env_names() -> list[str]:
    """The registered env names (custom ``module:function`` envs are accepted too, see the module doc)."""
    return sorted(REGISTRY)


def _custom_spec(name: str) -> EnvSpec:
    if name not in _CUSTOM:
        module_name, _, attr = name.partition(":")
        if os.getcwd() not in sys.path:  # console scripts do not put the working directory on the path
            sys.path.append(os.getcwd())
        try:
            factory = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"custom design env {name!r}: cannot import {attr!r} from {module_name!r}: {exc}"
                              ) from exc
        spec = factory()
        if not isinstance(spec, EnvSpec):
            raise ConfigError(f"custom design env {name!r}: {attr}() returned {type(spec).__name__}, "
                              "not an anima.design.envs.EnvSpec")
        _CUSTOM[name] = spec
    return _CUSTOM[name]


def get_spec(name: str, **overrides: Any) -> EnvSpec:
    """The env ``name`` (registered, or ``module:function``) with field overrides; unknown names/fields
    raise ConfigError."""
    if ":" in name:
        spec = _custom_spec(name)
    elif name in REGISTRY:
        spec = REGISTRY[name]
    else:
        raise ConfigError(f"unknown design env {name!r}; valid: {env_names()} or a custom 'module:function'")
    bad = sorted(set(overrides) - set(spec.__dataclass_fields__))
    if bad:
        raise ConfigError(f"EnvSpec has no field(s) {bad}")
    return replace(spec, **overrides) if overrides else spec


class BodyProbe:
    """Reads a design's state out of any model that holds its body (names: ``prefix`` + path codes).

    Used by :class:`DesignEnv` (prefix '') and by exported controllers driving a body attached into another
    model, so both see the same features.
    """

    def __init__(self, model: mujoco.MjModel, design: Design, prefix: str = ""):
        self.plane = design.space.plane
        self.hinges = design.space.hinges_per_joint
        self.root = model.body(f"{prefix}n0").id
        names = [[f"{prefix}j{c}_{k}" for k in range(self.hinges)] for c in design.codes()[1:]]
        self.qpos = np.array([[model.jnt_qposadr[model.joint(n).id] for n in row] for row in names],
                             np.int64).reshape(-1, self.hinges)
        self.dof = np.array([[model.jnt_dofadr[model.joint(n).id] for n in row] for row in names],
                            np.int64).reshape(-1, self.hinges)
        self.actuators = np.array([model.actuator(f"{prefix}m{c}_{k}").id for c in design.codes()[1:]
                                   for k in range(self.hinges)], np.int64)
        self._vel = np.zeros(6)

    def x(self, data: mujoco.MjData) -> float:
        return float(data.xpos[self.root, 0])

    def height(self, data: mujoco.MjData) -> float:
        return float(data.xpos[self.root, 2])

    def angle(self, data: mujoco.MjData) -> float:
        """Planar: the root's rotation about the plane normal (rad); 3D: its z axis's tilt from vertical."""
        r = data.xmat[self.root].reshape(3, 3)
        if self.plane == "xz":
            return float(np.arctan2(-r[2, 0], r[0, 0]))
        if self.plane == "xy":
            return float(np.arctan2(r[1, 0], r[0, 0]))
        return float(np.arccos(np.clip(r[2, 2], -1.0, 1.0)))

    def root_features(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        f = np.zeros(ROOT_FEATURES)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, self.root, self._vel, 0)
        f[0] = 0.0 if self.plane == "xy" else self.height(data)
        if self.plane == "3d":
            f[1:5] = data.xquat[self.root]
        else:
            a = self.angle(data)
            f[1:5] = [0.0, np.sin(a), np.cos(a), 0.0]
        f[5:8], f[8:11] = self._vel[3:6], self._vel[0:3]
        return np.clip(f, -10.0, 10.0)

    def features(self, model: mujoco.MjModel, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Fill the simulation features ``out[n, ROOT_FEATURES + JOINT_FEATURES]`` (see the module doc)."""
        out[0, :ROOT_FEATURES] = self.root_features(model, data)
        h = self.hinges
        out[1:, ROOT_FEATURES:ROOT_FEATURES + h] = data.qpos[self.qpos]
        out[1:, ROOT_FEATURES + 2:ROOT_FEATURES + 2 + h] = np.clip(data.qvel[self.dof], -10.0, 10.0)
        return out

    def apply(self, data: mujoco.MjData, controls: np.ndarray) -> None:
        """Write controls ``[n - 1, hinges]`` (node order) to the design's motors."""
        data.ctrl[self.actuators] = np.clip(np.asarray(controls, np.float64).reshape(-1), -1.0, 1.0)


def design_features(design: Design, spec: EnvSpec) -> dict[str, Any]:
    """The design part of an observation (``x``, ``parent``, ``code``, ``mask``; see the module doc)."""
    s = design.space
    depth, mask = design.depth(), design.action_mask()
    x = np.zeros((design.num_nodes, spec.design_dim), np.float32)
    a = s.attr_dim
    x[:, :a] = design.attrs
    x[np.arange(design.num_nodes), a + depth] = 1.0
    x[0, a + s.max_depth] = 1.0
    x[:, a + s.max_depth + 1] = mask[:, 1]
    x[:, a + s.max_depth + 2] = mask[:, 2]
    x[:, a + s.max_depth + 3] = design.num_children() / s.max_children
    return {"x": x, "parent": np.asarray(design.parent, np.int64), "code": design.codes(), "mask": mask}


def execution_observation(design: Design, spec: EnvSpec, probe: BodyProbe, model: mujoco.MjModel,
                          data: mujoco.MjData) -> dict[str, Any]:
    """The execution-stage observation of ``design`` read from any model holding its body (an exported body
    attached elsewhere: ``BodyProbe(model, design, prefix)``), for its controller's ``act``."""
    sim = np.zeros((design.num_nodes, spec.sim_dim), np.float32)
    return {**design_features(design, spec), "stage": EXECUTION, "sim": probe.features(model, data, sim)}


def warning_counts(data: mujoco.MjData) -> np.ndarray:
    """``[mjNWARNING]`` counts of every MuJoCo warning so far."""
    return np.array([w.number for w in data.warning], np.int64)


def new_warning(data: mujoco.MjData, before: np.ndarray) -> str | None:
    """The name of a MuJoCo warning raised since ``before`` (see :func:`warning_counts`), or None."""
    grew = np.flatnonzero(warning_counts(data) > before)
    return mujoco.mjtWarning(int(grew[0])).name if grew.size else None


@dataclass
class _Sim:
    model: mujoco.MjModel
    data: mujoco.MjData
    probe: BodyProbe
    warnings: np.ndarray  # warning counts at the last check
    x0: float = 0.0  # root x (m) at the execution start


@dataclass
class DesignEnv:
    """Transform2Act episodes on a design env (see the module docstring).

    ``skeleton_steps`` / ``attribute_steps``: N_s, N_z. ``fixed_design``: skip the transform stages.
    ``reset_noise``: uniform noise (rad, rad/s) on hinge angles and velocities at the execution start.
    ``max_exec_steps``: None or 0 keeps the env's own episode length.
    """

    env: str = "locomotion-2d"
    skeleton_steps: int = 5
    attribute_steps: int = 1
    fixed_design: dict | None = None
    reset_noise: float = 0.05
    max_exec_steps: int | None = None
    spec: EnvSpec = field(init=False)

    def __post_init__(self) -> None:
        overrides = {"max_exec_steps": int(self.max_exec_steps)} if self.max_exec_steps else {}
        self.spec = get_spec(self.env, **overrides)
        if self.skeleton_steps < 0 or self.attribute_steps < 0:
            raise ConfigError("skeleton_steps and attribute_steps must be >= 0")
        self._fixed = Design.from_dict(self.fixed_design) if self.fixed_design is not None else None
        self._fixed_model = self._compile(self._fixed) if self._fixed is not None else None
        self.observation_space = None  # structured observations (dicts), see the module docstring
        self.action_space = None
        self.rng = np.random.default_rng()
        self.design: Design = self.spec.initial(self.spec.space)
        self.stage, self.t = SKELETON, 0
        self.sim: _Sim | None = None
        self._design_obs: dict[str, Any] | None = None

    def _compile(self, design: Design) -> mujoco.MjModel:
        return build_model(design, self.spec.world, self.spec.terrain)

    # -- gymnasium API -----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t = 0
        self._design_obs = None
        if self._fixed is not None:
            self.design = self._fixed
            return self._start_execution(), {}
        self.design = self.spec.initial(self.spec.space)
        self.sim = None
        self.stage = SKELETON if self.skeleton_steps > 0 else ATTRIBUTE
        if self.stage == ATTRIBUTE and self.attribute_steps == 0:
            return self._start_execution(), {}
        return self.observation(), {}

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        if self.stage == SKELETON:
            self.design = self.design.apply_skeleton(np.asarray(action).reshape(-1))
            self._design_obs = None
            self.t += 1
            if self.t >= self.skeleton_steps:
                self.stage, self.t = ATTRIBUTE, 0
                if self.attribute_steps == 0:
                    return self._start_execution(), 0.0, False, False, {}
            return self.observation(), 0.0, False, False, {}
        if self.stage == ATTRIBUTE:
            self.design = self.design.apply_attributes(np.asarray(action, np.float32))
            self._design_obs = None
            self.t += 1
            if self.t >= self.attribute_steps:
                return self._start_execution(), 0.0, False, False, {}
            return self.observation(), 0.0, False, False, {}
        return self._execute(action)

    # -- stages ----------------------------------------------------------------------------------------
    def _start_execution(self) -> dict:
        self.stage, self.t = EXECUTION, 0
        if self._fixed_model is not None:
            model = self._fixed_model
            if self.sim is None:
                self.sim = _Sim(model, mujoco.MjData(model), BodyProbe(model, self.design), np.zeros(0, np.int64))
            mujoco.mj_resetData(model, self.sim.data)
        else:
            model = self._compile(self.design)
            self.sim = _Sim(model, mujoco.MjData(model), BodyProbe(model, self.design), np.zeros(0, np.int64))
        data, probe = self.sim.data, self.sim.probe
        if self.reset_noise > 0 and probe.qpos.size:
            data.qpos[probe.qpos.ravel()] += self.rng.uniform(-self.reset_noise, self.reset_noise, probe.qpos.size)
            data.qvel[probe.dof.ravel()] += self.rng.uniform(-self.reset_noise, self.reset_noise, probe.dof.size)
        mujoco.mj_forward(model, data)
        self.sim.warnings = warning_counts(data)
        self.sim.x0 = probe.x(data)
        return self.observation()

    def _execute(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        sim, spec = self.sim, self.spec
        assert sim is not None
        u = np.clip(np.nan_to_num(np.asarray(action, np.float64).reshape(-1)), -1.0, 1.0)
        if u.shape[0] != sim.probe.actuators.size:
            raise ValueError(f"need {sim.probe.actuators.size} controls, got {u.shape[0]}")
        sim.probe.apply(sim.data, u)
        x_before = sim.probe.x(sim.data)
        for _ in range(spec.frame_skip):
            mujoco.mj_step(sim.model, sim.data)
        self.t += 1
        failure = self._failure()
        if failure is not None:
            return self.observation(zero_sim=True), 0.0, True, False, {"sim_unstable": True,
                                                                         "mujoco_warning": failure}
        state = StepState(sim.model, sim.data, x_before, sim.probe.x(sim.data), spec.control_dt,
                          sim.probe.height(sim.data), sim.probe.angle(sim.data), u, self.t)
        terms = spec.reward(spec, state)
        reward = float(sum(terms.values()))
        done = bool(spec.terminate(spec, state))
        truncated = self.t >= spec.max_exec_steps and not done
        info = {f"reward/{k}": v for k, v in terms.items()}
        info["x"] = state.x_after - sim.x0  # forward distance so far (m)
        return self.observation(), reward, done, bool(truncated), info

    def _failure(self) -> str | None:
        """Why the simulation can no longer be trusted (a new MuJoCo warning, a blow-up), or None."""
        sim = self.sim
        assert sim is not None
        warning = new_warning(sim.data, sim.warnings)
        if warning is not None:
            return warning
        if not (np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()):
            return "non-finite state"
        if np.abs(sim.data.qvel).max(initial=0.0) > MAX_QVEL:
            return "qvel above 1e3"
        return None

    # -- observations ----------------------------------------------------------------------------------
    def design_features(self) -> dict[str, Any]:
        """The stage-independent part of the observation (cached until the design changes)."""
        if self._design_obs is None:
            self._design_obs = design_features(self.design, self.spec)
        return self._design_obs

    def observation(self, zero_sim: bool = False) -> dict[str, Any]:
        obs = dict(self.design_features())
        obs["stage"] = self.stage
        sim = np.zeros((self.design.num_nodes, self.spec.sim_dim), np.float32)
        if self.stage == EXECUTION and self.sim is not None and not zero_sim:
            self.sim.probe.features(self.sim.model, self.sim.data, sim)
        obs["sim"] = sim
        return obs

    # -- helpers ---------------------------------------------------------------------------------------
    @property
    def num_controls(self) -> int:
        return self.design.num_joints * self.spec.space.hinges_per_joint

    def close(self) -> None:
        self.sim = None
