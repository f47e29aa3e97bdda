"""The design environments and their registry: one env class, four registry entries.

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
the root row holds ``ROOT_FEATURES`` = height, orientation (planar: 0, sin, cos, 0 padding; 3D: quaternion
wxyz), linear velocity (3, world frame) and angular velocity (3), the other rows their hinge angles and
velocities (clipped to +-10 rad/s) in the last ``2 * hinges`` columns.

``fixed_design`` (random graph search, or evaluating a final design) skips the transform stages: episodes
start in execution with that design.

The registered envs (initial design, reward, termination):

- ``locomotion-2d``: planar (x-z). D_0: a root sphere with two one-segment legs at +-30 deg from vertical.
  Reward per step: forward speed dx/dt (m/s) + alive bonus 0.5 - 1e-3 * sum(u^2). Terminates when the root
  centre drops below (root radius + 0.02 m), i.e. the torso touches the ground.
- ``locomotion-3d``: flat ground, free root. D_0: a root sphere with three two-segment legs (hip out,
  shank down) 120 deg apart. Reward: speed along +x + 0.5 alive - 1e-3 * sum(u^2); same termination.
- ``swimmer``: planar (x-y) in a viscous fluid (density 4000 kg/m^3, viscosity 0.1, as gym's Swimmer), no
  contacts. D_0: a root sphere with a two-segment tail. Reward: speed along +x - 1e-4 * sum(u^2);
  no termination, only the time limit.
- ``gap-crosser``: planar (x-z) over platforms with 0.5 m gaps every 2 m (the first at x = 2 m), pit 1 m
  down. D_0 as locomotion-2d. Reward: forward speed + 0.5 alive - 1e-3 * sum(u^2); terminates when the
  torso touches a platform or the root falls below the platforms (z < root radius + 0.02 m).

All: timestep 5 ms, 8 substeps per control step (25 Hz), ``max_exec_steps`` 200 (8 s); a simulation that
blows up (non-finite or |qvel| > 1e3) ends the episode with ``info['sim_unstable']``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from anima.design.build import World, build_model
from anima.design.graph import Design, DesignSpace, make_design
from anima.errors import ConfigError

SKELETON, ATTRIBUTE, EXECUTION = 0, 1, 2
STAGES = ("skeleton", "attribute", "execution")
ROOT_FEATURES = 11  # height, orientation (4), linear velocity (3), angular velocity (3)


@dataclass(frozen=True)
class EnvSpec:
    """One registered design env."""

    name: str
    space: DesignSpace
    world: World
    initial: Callable[[DesignSpace], Design]
    alive_bonus: float = 0.5
    ctrl_cost: float = 1e-3
    terminate_on_fall: bool = True
    frame_skip: int = 8
    max_exec_steps: int = 200
    doc: str = ""

    @property
    def joint_feature_dim(self) -> int:
        return 2 * self.space.hinges_per_joint

    @property
    def sim_dim(self) -> int:
        return ROOT_FEATURES + 2 * 2  # room for 2 hinges so every env has the same width

    @property
    def design_dim(self) -> int:
        return self.space.attr_dim + self.space.max_depth + 4


def _biped(space: DesignSpace) -> Design:
    s, c = np.sin(np.radians(30)) * 0.35, np.cos(np.radians(30)) * 0.35
    return make_design(space, [(0, [s, 0, -c]), (0, [-s, 0, -c])], root_radius=0.1, radius=0.05, gear=80)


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
REGISTRY: dict[str, EnvSpec] = {
    "locomotion-2d": EnvSpec("locomotion-2d", _PLANAR, World(plane="xz"), _biped,
                             doc="planar walker on flat ground, reward forward speed"),
    "locomotion-3d": EnvSpec("locomotion-3d", DesignSpace(plane="3d", max_depth=4, max_children=3, max_nodes=20),
                             World(plane="3d"), _tripod, doc="3D walker on flat ground, reward speed along +x"),
    "swimmer": EnvSpec("swimmer", DesignSpace(plane="xy", max_depth=4, max_children=3, max_nodes=20),
                       World(plane="xy", terrain="none", density=4000.0, viscosity=0.1), _tail,
                       alive_bonus=0.0, ctrl_cost=1e-4, terminate_on_fall=False,
                       doc="planar swimmer in viscous fluid, reward speed along +x"),
    "gap-crosser": EnvSpec("gap-crosser", _PLANAR, World(plane="xz", terrain="gaps"), _biped,
                           doc="planar walker over periodic gaps, reward forward speed"),
}


def env_names() -> list[str]:
    return sorted(REGISTRY)


def get_spec(name: str, **overrides: Any) -> EnvSpec:
    """The registered env ``name`` with field overrides; unknown names/fields raise ConfigError."""
    if name not in REGISTRY:
        raise ConfigError(f"unknown design env {name!r}; valid: {env_names()}")
    spec = REGISTRY[name]
    bad = sorted(set(overrides) - set(spec.__dataclass_fields__))
    if bad:
        raise ConfigError(f"EnvSpec has no field(s) {bad}")
    return replace(spec, **overrides) if overrides else spec


@dataclass
class _Sim:
    model: mujoco.MjModel
    data: mujoco.MjData
    hinge_qpos: np.ndarray  # [n-1, h] qpos addresses of each joint's hinges
    hinge_dof: np.ndarray  # [n-1, h]
    root_radius: float
    x0: float = 0.0


@dataclass
class DesignEnv:
    """Transform2Act episodes on a registered env (see the module docstring).

    ``skeleton_steps`` / ``attribute_steps``: N_s, N_z. ``fixed_design``: skip the transform stages.
    ``reset_noise``: uniform noise (rad, rad/s) on hinge angles and velocities at the execution start.
    """

    env: str = "locomotion-2d"
    skeleton_steps: int = 5
    attribute_steps: int = 1
    fixed_design: dict | None = None
    reset_noise: float = 0.05
    max_exec_steps: int | None = None
    spec: EnvSpec = field(init=False)

    def __post_init__(self) -> None:
        overrides = {} if self.max_exec_steps is None else {"max_exec_steps": int(self.max_exec_steps)}
        self.spec = get_spec(self.env, **overrides)
        if self.skeleton_steps < 0 or self.attribute_steps < 0:
            raise ConfigError("skeleton_steps and attribute_steps must be >= 0")
        self._fixed = Design.from_dict(self.fixed_design) if self.fixed_design is not None else None
        self.observation_space = None  # structured observations (dicts), see the module docstring
        self.action_space = None
        self.rng = np.random.default_rng()
        self.design: Design = self.spec.initial(self.spec.space)
        self.stage, self.t = SKELETON, 0
        self.sim: _Sim | None = None
        self._design_obs: dict[str, Any] | None = None

    # -- gymnasium API -----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t = 0
        self._design_obs = None
        if self._fixed is not None:
            self.design = self._fixed.copy()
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
        model = build_model(self.design, self.spec.world)
        data = mujoco.MjData(model)
        h = self.spec.space.hinges_per_joint
        names = [[f"j{c}_{k}" for k in range(h)] for c in self.design.codes()[1:]]
        qadr = np.array([[model.jnt_qposadr[model.joint(n).id] for n in row] for row in names], np.int64)
        dadr = np.array([[model.jnt_dofadr[model.joint(n).id] for n in row] for row in names], np.int64)
        s = self.spec.space
        self.sim = _Sim(model, data, qadr.reshape(-1, h), dadr.reshape(-1, h),
                        s.root_scale * s.radius(self.design.attrs[0]))
        if self.reset_noise > 0 and qadr.size:
            data.qpos[qadr.ravel()] += self.rng.uniform(-self.reset_noise, self.reset_noise, qadr.size)
            data.qvel[dadr.ravel()] += self.rng.uniform(-self.reset_noise, self.reset_noise, dadr.size)
        mujoco.mj_forward(model, data)
        self.sim.x0 = float(data.qpos[0])
        return self.observation()

    def _execute(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        sim, spec = self.sim, self.spec
        assert sim is not None
        u = np.clip(np.nan_to_num(np.asarray(action, np.float64).reshape(-1)), -1.0, 1.0)
        if u.shape[0] != sim.model.nu:
            raise ValueError(f"need {sim.model.nu} controls, got {u.shape[0]}")
        sim.data.ctrl[:] = u
        x_before = float(sim.data.qpos[0])
        for _ in range(spec.frame_skip):
            mujoco.mj_step(sim.model, sim.data)
        self.t += 1
        dt = spec.frame_skip * sim.model.opt.timestep
        unstable = (sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0  # MuJoCo reset the state
                    or not (np.isfinite(sim.data.qpos).all() and np.abs(sim.data.qvel).max(initial=0) < 1e3))
        if unstable:
            return self.observation(zero_sim=True), 0.0, True, False, {"sim_unstable": True}
        forward = (float(sim.data.qpos[0]) - x_before) / dt
        ctrl = spec.ctrl_cost * float(np.sum(u * u))
        reward = forward + spec.alive_bonus - ctrl
        fell = spec.terminate_on_fall and self._root_height() < sim.root_radius + 0.02
        truncated = self.t >= spec.max_exec_steps and not fell
        info = {"reward/forward": forward, "reward/alive": spec.alive_bonus, "reward/ctrl": -ctrl,
                "x": float(sim.data.qpos[0]) - sim.x0}
        return self.observation(), reward, bool(fell), bool(truncated), info

    def _root_height(self) -> float:
        assert self.sim is not None
        return float(self.sim.data.xpos[1, 2])  # the root body's world height

    # -- observations ----------------------------------------------------------------------------------
    def design_features(self) -> dict[str, Any]:
        """The stage-independent part of the observation (cached until the design changes)."""
        if self._design_obs is None:
            d, s = self.design, self.spec.space
            depth = d.depth()
            mask = d.action_mask()
            x = np.zeros((d.num_nodes, self.spec.design_dim), np.float32)
            a = s.attr_dim
            x[:, :a] = d.attrs
            x[np.arange(d.num_nodes), a + depth] = 1.0
            x[0, a + s.max_depth] = 1.0
            x[:, a + s.max_depth + 1] = mask[:, 1]
            x[:, a + s.max_depth + 2] = mask[:, 2]
            x[:, a + s.max_depth + 3] = d.num_children() / s.max_children
            self._design_obs = {"x": x, "parent": np.asarray(d.parent, np.int64), "code": d.codes(),
                                "mask": mask}
        return self._design_obs

    def observation(self, zero_sim: bool = False) -> dict[str, Any]:
        obs = dict(self.design_features())
        obs["stage"] = self.stage
        sim = np.zeros((self.design.num_nodes, self.spec.sim_dim), np.float32)
        if self.stage == EXECUTION and self.sim is not None and not zero_sim:
            sim[0, :ROOT_FEATURES] = self._root_features()
            q = self.sim.data.qpos[self.sim.hinge_qpos]
            qd = np.clip(self.sim.data.qvel[self.sim.hinge_dof], -10.0, 10.0)
            h = self.spec.space.hinges_per_joint
            sim[1:, ROOT_FEATURES:ROOT_FEATURES + h] = q
            sim[1:, ROOT_FEATURES + 2:ROOT_FEATURES + 2 + h] = qd
        obs["sim"] = sim
        return obs

    def _root_features(self) -> np.ndarray:
        assert self.sim is not None
        qp, qv = self.sim.data.qpos, self.sim.data.qvel
        f = np.zeros(ROOT_FEATURES)
        if self.spec.world.plane == "3d":
            f[0], f[1:5], f[5:8], f[8:11] = qp[2], qp[3:7], qv[0:3], qv[3:6]
        else:
            f[0] = self.sim.data.xpos[1, 2] if self.spec.world.plane == "xz" else 0.0
            f[1:5] = [0.0, np.sin(qp[2]), np.cos(qp[2]), 0.0]
            f[5:8] = [qv[0], qv[1], 0.0]
            f[8:11] = [0.0, 0.0, qv[2]]
        return np.clip(f, -10.0, 10.0)

    # -- helpers ---------------------------------------------------------------------------------------
    @property
    def num_controls(self) -> int:
        return self.design.num_joints * self.spec.space.hinges_per_joint

    def close(self) -> None:
        self.sim = None
