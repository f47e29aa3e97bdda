"""Humanoid motion imitation with residual force control, as batched arrays and as a gymnasium env.

``ImitationVecEnv`` simulates N worlds of one MuJoCo model. Its physics sits behind one call per policy
step (:mod:`anima.sim.physics`: ``substeps`` MuJoCo steps of every world in C, 450 Hz physics and a 30 Hz
policy by default); observations, rewards and terminations are array operations over all worlds, with no
Python loop over worlds or joints. ``ImitationEnv`` is the same env with the gymnasium API (N = 1).

Action: PD targets for every hinge (residual on the next reference pose by default, the thesis's AddAct),
then the residual-force action of the chosen RFC mode:

- ``none``: nothing (the DeepMimic baseline),
- ``implicit``: 6 numbers, a root wrench of up to ``residual_force_scale`` N / N m per unit (force in the
  heading frame, torque in the root frame), held over the substeps,
- ``explicit``: 6 numbers per body in ``explicit_bodies`` (contact point, force; body frame), applied as a
  world-frame wrench at the body's center of mass (``xfrc_applied``), so the force moves with the body
  during the substeps.

Clips: one clip (``clip``), or a library of clips on the humanoid's skeleton handed to the env
(``motions``, e.g. from :mod:`anima.track.library`); each world tracks its own (clip, frame) of one
concatenated :class:`~anima.sim.reference.Reference`. One clip is the library of one.

Observation (``observation``; heading frame of the simulated root, so it does not depend on where the
humanoid faces):

- ``imitation`` (one clip, as DeepMimic): root height, root tilt, hinge angles, root linear and angular
  velocity, hinge velocities, the phase (sin, cos; ``phase_obs``), and the next reference frame:
  hinge-angle differences, root height, root tilt, the root position offset to the reference, root
  velocities, and the heading difference (sin, cos), so the policy can correct global drift and heading.
- ``tracking`` (any clip, no phase): the same simulated state plus every body's position relative to the
  root and linear velocity, then for each of the reference frames ``future_frames`` steps ahead: every
  body's position offset (reference - simulated), rotation offset (q_sim^-1 q_ref, w >= 0) and velocity
  offset. A policy that reads only this can track a clip it never saw.

Episodes start at a random reference frame (reference-state initialization; over a library, a sampling
segment is drawn first, with weights the learner may set per iteration: :meth:`set_learner_state`) and
end (``terminated``) when a body other than the feet touches the floor while its reference bone is higher
than ``contact_allowance`` (a fall; contact sensors floor-vs-body), when the mean joint position error exceeds
``max_joint_error``, when the root drops ``fall_height`` below the clip's lowest root height, when the
simulation blows up (``info["sim_unstable"]``), or when a non-cyclic clip reaches its last frame
(``info["clip_end"]``: nothing follows, so no value is bootstrapped past the clip). Cyclic clips loop
with the root offset carried over and are truncated after ``episode_steps``.

Arrays: one implementation of the step for numpy arrays and for torch tensors (:func:`frames.namespace`).
``physics: c`` steps numpy arrays, bit for bit as before the device path existed; ``physics: warp`` is the
device path: Warp's state as torch tensors on its device, the reference tables moved there once, the
observations, rewards, flags, info and resets (:meth:`ImitationVecEnv.reset_done`) computed there, with
no copy to the host and no branch on the data.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from anima.config import option
from anima.humanoid import HumanoidConfig, build_humanoid, retarget
from anima.humanoid.builder import FLOOR_NAME
from anima.humanoid.presets import humanoid_skeleton
from anima.motion import load_motion
from anima.motion.motion import Motion
from anima.paths import MOCAP_ASSETS
from anima.sim import frames
from anima.sim.control import implicit_residual_wrench, stable_pd_torque
from anima.sim.physics import BatchPhysics, LoopPhysics, body_velocities
from anima.sim.reference import build_reference
from anima.sim.rewards import (
    IMITATION_TERMS,
    REWARD_TERMS,
    RewardConfig,
    WeightedMean,
    end_effector_reward,
    pose_reward,
    residual_reward,
    residual_scale,
    root_pose_reward,
    root_position_reward,
    root_velocity_reward,
    term_weights,
    velocity_reward,
)

RFC_MODES = ("none", "implicit", "explicit")
OBSERVATIONS = ("imitation", "tracking")
PHYSICS_BACKENDS = ("c", "warp")
END_EFFECTOR_PATTERN = re.compile(r"foot|ankle|wrist|hand|head", re.IGNORECASE)
FOOT_PATTERN = re.compile(r"foot|ankle|toe", re.IGNORECASE)
DEFAULT_CLIP = str(MOCAP_ASSETS / "02_01.amc")
DEFAULT_SKELETON = str(MOCAP_ASSETS / "08.asf")


@dataclass(frozen=True)
class SimState:
    """What the features of worlds ``rows`` need of their simulated root, computed once per step: state
    rows, heading (yaw), the cosine and sine that turn world vectors into the heading frame, the tilt (root
    orientation without heading) and the root linear velocity in the heading frame."""

    qpos: Any
    qvel: Any
    heading: Any
    cos: Any
    sin: Any
    tilt: Any
    lin_vel: Any

    @classmethod
    def of(cls, physics, rows: Any) -> SimState:
        qpos, qvel = physics.qpos[rows], physics.qvel[rows]
        heading = frames.yaw(qpos[:, 3:7])
        xp = frames.namespace(qpos)
        back = -heading  # the angle that turns world vectors into the heading frame
        cos, sin = xp.cos(back), xp.sin(back)
        return cls(qpos, qvel, heading, cos, sin, frames.dehead(qpos[:, 3:7], heading),
                   frames.turn(qvel[:, :3], cos, sin))

    def features(self) -> list[Any]:
        """The simulated state both observations start with: root height and tilt, hinge angles, root
        linear (heading frame) and angular velocity, hinge velocities."""
        return [self.qpos[:, 2:3], self.tilt, self.qpos[:, 7:], self.lin_vel, self.qvel[:, 3:]]


@dataclass(frozen=True)
class ImitationConfig:
    clip: str = option(DEFAULT_CLIP, "motion clip (ASF/AMC, BVH, DeepMimic)")
    skeleton: str = option("", "skeleton file for an AMC clip (default: found next to it, else subject 08)")
    humanoid: str = option("auto", "humanoid preset the clip is retargeted onto (auto: cmu08 for CMU ASF/AMC "
                                   "clips, else a humanoid built from the clip's own skeleton)")
    source_fps: float = option(0.0, "capture rate of the clip file (0 = the reader's: the BVH frame time, CMU "
                                    "AMC 120 Hz or 60 Hz for subjects 87-89)")
    start_frame: int = option(0, "first frame of the clip to use (source frame rate)")
    end_frame: int = option(0, "one past the last frame to use (0 = to the end)")
    sim_hz: float = option(450.0, "physics rate")
    policy_hz: float = option(30.0, "policy rate (the reference is resampled to it)")
    rfc: str = option("implicit", "residual forces: none, implicit or explicit")
    residual_force_scale: float = option(100.0, "newtons (and N m) per unit of residual action")
    residual_limit: float = option(1.0, "bound of each residual action, in units of residual_force_scale")
    explicit_bodies: tuple[str, ...] = option((), "bodies for explicit residual forces (default: root and feet)")
    contact_point_scale: float = option(0.2, "meters per unit of explicit contact-point action")
    residual_action: bool = option(True, "actions are offsets from the next reference pose (AddAct)")
    stable_pd: bool = option(False, "stable PD in Python per substep instead of MuJoCo's implicit PD")
    physics: str = option("c", "physics backend: c (MuJoCo C, mujoco.batch) or warp (MuJoCo Warp on the GPU, else "
                               "the CPU; pip install 'anima[warp]'; the env's arrays are then torch tensors on "
                               "Warp's device)")
    gain_scale: float = option(1.0, "multiplier on every PD gain")
    phase_obs: bool = option(True, "observe the clip phase (single-clip imitation, as DeepMimic)")
    episode_steps: int = option(200, "episode length of cyclic clips (non-cyclic clips end with the clip)")
    max_joint_error: float = option(0.5, "end the episode when the mean joint error exceeds this (m)")
    contact_termination: bool = option(True, "end the episode when a body other than the feet touches the ground "
                                         "where the reference keeps it above contact_allowance")
    contact_allowance: float = option(0.2, "reference bones lower than this (m) may touch the ground (hands in a "
                                       "cartwheel)")
    fall_height: float = option(0.3, "end the episode when the root is this far below the clip's lowest root (m)")
    ground_clearance: float = option(0.0, "lowest joint of the reference above the floor (m)")
    random_start: bool = option(True, "reference-state initialization at a random frame")
    observation: str = option("imitation", "imitation (one clip, phase) or tracking (any clip: future frames)")
    future_frames: tuple[int, ...] = option((1, 2, 4, 8, 15), "reference frames ahead seen by the tracking "
                                            "observation (policy steps)")
    segment_seconds: float = option(0.0, "start-frame sampling segments of this length (0 = whole clips); the "
                                         "learner weights them (hard-negative sampling)")
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        from anima.errors import ConfigError

        problems = []
        if self.rfc not in RFC_MODES:
            problems.append(f"rfc must be one of {RFC_MODES}, not {self.rfc!r}")
        if self.physics not in PHYSICS_BACKENDS:
            problems.append(f"physics must be one of {PHYSICS_BACKENDS}, not {self.physics!r}")
        if self.physics == "warp" and self.stable_pd:
            problems.append("stable_pd runs Python per substep: it needs physics c, not warp")
        if self.observation not in OBSERVATIONS:
            problems.append(f"observation must be one of {OBSERVATIONS}, not {self.observation!r}")
        if not self.future_frames or min(self.future_frames) < 1:
            problems.append("future_frames must be a non-empty list of steps >= 1")
        if self.segment_seconds < 0:
            problems.append("segment_seconds must be >= 0")
        ratio = self.sim_hz / self.policy_hz if self.policy_hz > 0 else 0.0
        if self.sim_hz <= 0 or self.policy_hz <= 0 or abs(ratio - round(ratio)) > 1e-6:
            problems.append("sim_hz must be a positive integer multiple of policy_hz")
        if self.episode_steps <= 0 or self.max_joint_error <= 0:
            problems.append("episode_steps and max_joint_error must be > 0")
        if not Path(self.clip).is_file():
            problems.append(f"clip not found: {self.clip}")
        if problems:
            raise ConfigError("ImitationConfig: " + "; ".join(problems))

    @property
    def substeps(self) -> int:
        return round(self.sim_hz / self.policy_hz)


def norm(v: Any) -> Any:
    """Euclidean norms over the last axis; the arithmetic of ``np.linalg.norm(v, axis=-1)``, bit for bit,
    without its argument handling."""
    return frames.namespace(v).sqrt(frames.total(v * v, axis=-1))


class ImitationVecEnv:
    """N imitation envs sharing one model; the batched-env protocol of :class:`anima.rl.rollout.BatchedEnvFn`.

    ``motions``: a library of clips already on ``cfg.humanoid``'s skeleton (``cfg.clip`` is then unused).
    ``host_arrays``: numpy arrays even with ``physics: warp`` (Warp's host mirrors); by default that backend
    makes this env's device path: every array of the step, the tables it reads and the resets are torch
    tensors on Warp's device (:attr:`array_device`, :meth:`reset_done`).
    Episode records of a rollout carry ``track/clip``, ``track/segment`` (the sampling segment the episode
    started in) and ``track/failed`` (it ended before its clip did), for the learner's sampling weights.
    """

    episode_info_keys = ("track/clip", "track/segment", "track/failed")

    def __init__(self, cfg: ImitationConfig = ImitationConfig(), num_envs: int = 1,
                 motions: Sequence[Motion] | None = None, host_arrays: bool = False):
        self.cfg = cfg
        self.num_envs = num_envs
        self.host_arrays = host_arrays
        if motions is None:
            source = load_motion(cfg.clip, skeleton=cfg.skeleton or None, fps=cfg.source_fps or None)
            if cfg.start_frame or cfg.end_frame:
                source = source.slice(cfg.start_frame, cfg.end_frame or None)
            skeleton = humanoid_skeleton(cfg.humanoid, source)
            motions = [retarget(source, skeleton)]
        else:
            skeleton = humanoid_skeleton(cfg.humanoid, motions[0])
        hcfg = HumanoidConfig(timestep=1.0 / cfg.sim_hz, actuators=not cfg.stable_pd, gain_scale=cfg.gain_scale)
        self.humanoid = build_humanoid(skeleton, hcfg)
        names = skeleton.names
        self.is_foot = np.array([bool(FOOT_PATTERN.search(n)) for n in names])
        self.fall_joints = np.flatnonzero(~self.is_foot)  # bodies whose floor contact may be a fall
        self.model = self._with_fall_sensors(self.humanoid, self.fall_joints)
        self.body_ids = self.humanoid.body_ids
        # the skeleton's bodies in a [N, nbody, ...] array: a slice (a view, no copy) when their ids follow
        # one another, as the builder makes them
        consecutive = np.array_equal(self.body_ids, np.arange(self.body_ids[0], self.body_ids[0] + len(names)))
        self.bodies = slice(int(self.body_ids[0]), int(self.body_ids[-1]) + 1) if consecutive else self.body_ids
        self.parent_index = skeleton.parents
        self.ee_index = np.array([i for i, n in enumerate(names) if END_EFFECTOR_PATTERN.search(n)])
        self.tracking = cfg.observation == "tracking"
        self.physics = self._build_physics(num_envs)
        # the arrays of the step: numpy, or torch tensors on the physics' device (physics warp), where every
        # table below goes once (on numpy float64, frames.moved is the table itself)
        like = self.physics.qpos
        self.xp, self.dtype = frames.namespace(like), like.dtype
        self.ref = build_reference(motions, self.model, self.body_ids, self.parent_index, self.ee_index,
                                   cfg.policy_hz, cfg.ground_clearance)
        self._phase = frames.moved(self._phase_table(), like) if cfg.phase_obs else None
        self._sink_height = frames.moved(self.ref.clip_min_root - cfg.fall_height, like)  # [C]
        self.future = frames.moved(np.asarray(cfg.future_frames, dtype=np.int64), like)
        self.segment_clip, self.segment_first, self.segment_last = self._segments()
        self.segment_weights = (self.segment_last - self.segment_first + 1).astype(np.float64)
        self._device_segments: list[Any] | None = None  # the segment tables on the device path's device
        self.num_hinges = skeleton.num_dofs
        self.body_pose_weight = frames.moved(np.where(self.is_foot[1:], cfg.reward.foot_pose_weight, 1.0), like)
        self.weights = term_weights(cfg.reward, cfg.rfc)
        self._reward_mean = WeightedMean(REWARD_TERMS, self.weights)
        self._imitation_mean = WeightedMean(IMITATION_TERMS, self.weights)
        # with the default weights (no joint velocity term) the imitation terms are the reward's first terms,
        # so the imitation mean is a partial sum of the reward's (no second sum over the terms)
        imitation = self._imitation_mean.names
        leading = bool(imitation) and self._reward_mean.names[:len(imitation)] == imitation
        self._imitation_row = len(imitation) - 1 if leading else None
        self.k_residual = residual_scale(cfg.reward, cfg.rfc)
        self.explicit_ids = self._explicit_bodies(names)
        self.num_residual = {"none": 0, "implicit": 6, "explicit": 6 * len(self.explicit_ids)}[cfg.rfc]
        low = np.concatenate([np.full(self.num_hinges, -np.pi), np.full(self.num_residual, -cfg.residual_limit)])
        self.action_space = gym.spaces.Box(low.astype(np.float32), -low.astype(np.float32), dtype=np.float32)
        self.ref = self.ref.on(like)
        self.fall_joints, self.ee_index = frames.moved(self.fall_joints, like), frames.moved(self.ee_index, like)
        self.parent_index = frames.moved(np.asarray(self.parent_index), like)
        self.explicit_ids = frames.moved(self.explicit_ids, like)
        if not isinstance(self.bodies, slice):
            self.bodies = frames.moved(self.bodies, like)
        xp, where = self.xp, like.device
        self._target = xp.zeros((num_envs, self.num_hinges), dtype=self.dtype, device=where)
        self._residual = xp.zeros((num_envs, self.num_residual), dtype=self.dtype, device=where)
        self.t = xp.zeros(num_envs, dtype=xp.int64, device=where)
        self.episode_start = xp.zeros(num_envs, dtype=xp.int64, device=where)
        self.clip = xp.zeros(num_envs, dtype=xp.int64, device=where)
        self.segment = xp.zeros(num_envs, dtype=xp.int64, device=where)
        self.rngs = [np.random.default_rng(i) for i in range(num_envs)]
        if self.array_device is None:
            for i in range(num_envs):
                self.reset_one(i, seed=i)
        else:  # one batched reset on the device (a world at a time would refresh every world each time)
            self.start_generator = self._start_generator(0)
            self.reset_done(xp.ones(num_envs, dtype=xp.bool, device=where))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=tuple(self.observe().shape[1:]),
                                                dtype=np.float32)

    def _build_physics(self, num_envs: int) -> Any:
        """The physics backend of ``cfg``: MuJoCo C (numpy arrays), stable PD in Python (numpy), or MuJoCo
        Warp with torch tensors on its device (the env's device path; numpy host arrays with
        ``host_arrays``)."""
        cfg = self.cfg
        if cfg.stable_pd:
            return LoopPhysics(self.model, num_envs, self._stable_pd_substep, velocities=self.tracking)
        if cfg.physics == "warp":
            from anima.sim.warp_physics import WarpPhysics  # optional extra: imported only when asked for

            return WarpPhysics(self.model, num_envs, velocities=self.tracking,
                               arrays="numpy" if self.host_arrays else "torch")
        return BatchPhysics(self.model, num_envs, velocities=self.tracking)

    @property
    def array_device(self) -> Any:
        """The torch device of the env's arrays (observations, rewards, flags, info), None for numpy."""
        return None if self.xp is np else self.physics.qpos.device

    @staticmethod
    def _with_fall_sensors(humanoid, joints: np.ndarray) -> mujoco.MjModel:
        """The humanoid's model plus one contact sensor (floor vs body, 'found') per body in ``joints``."""
        spec = humanoid.spec.copy()
        for j in joints:
            body = spec.bodies[int(humanoid.body_ids[j])].name
            spec.add_sensor(name=f"floor_contact_{body}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                            objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body, reftype=mujoco.mjtObj.mjOBJ_GEOM,
                            refname=FLOOR_NAME, intprm=[1, 0, 1])
        return spec.compile()

    def _phase_table(self) -> np.ndarray:
        """(sin, cos) of the clip phase of every reference row [F, 2]: a function of the row alone, so
        computed once rather than every step."""
        ref = self.ref
        rows = np.arange(len(ref.qpos))
        clip = np.repeat(np.arange(ref.num_clips), ref.clip_frames)
        phase = 2 * np.pi * (ref.local_frame(rows, clip) / np.maximum(ref.clip_frames[clip] - 1, 1))
        return np.stack([np.sin(phase), np.cos(phase)], axis=1)

    def _explicit_bodies(self, names: list[str]) -> np.ndarray:
        if self.cfg.rfc != "explicit":
            return np.zeros(0, dtype=int)
        chosen = self.cfg.explicit_bodies or tuple(
            [names[0]] + [n for n in names if re.search(r"foot|ankle", n, re.IGNORECASE)])
        return np.array([self.humanoid.body_id(n) for n in chosen])

    # -- episodes ---------------------------------------------------------------------------------------
    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start-frame sampling segments: (clip, first start frame, last start frame) per segment. A clip's
        starts are frames 0..T-2 (an episode needs one step), cut into ``segment_seconds`` pieces."""
        ref, seconds = self.ref, self.cfg.segment_seconds
        last = np.maximum(ref.clip_frames - 2, 0)
        size = max(round(seconds * self.cfg.policy_hz), 1) if seconds > 0 else None
        counts = np.ones(ref.num_clips, np.int64) if size is None else last // size + 1
        clip = np.repeat(np.arange(ref.num_clips), counts)
        piece = np.arange(len(clip)) - np.repeat(np.cumsum(counts) - counts, counts)
        first = piece * (size or 0)
        final = np.where(piece == counts[clip] - 1, last[clip], first + (size or 1) - 1)
        return clip, first, final

    def set_learner_state(self, state: dict | None) -> None:
        """Per-iteration state from the learner: ``{"segment_weights": [S]}`` (relative sampling weights of
        the segments; None keeps the default, proportional to segment length)."""
        if state and state.get("segment_weights") is not None:
            weights = np.asarray(state["segment_weights"], dtype=np.float64)
            if weights.shape != self.segment_weights.shape or not np.all(weights >= 0) or weights.sum() <= 0:
                raise ValueError(f"segment_weights: expected {self.segment_weights.shape} weights >= 0, "
                                 f"got {weights.shape}")
            self.segment_weights = weights
            self._device_segments = None  # the device path sends the new weights with its next reset

    def replace_clip(self, slot: int, motion: Motion) -> None:
        """Library clip ``slot`` becomes ``motion`` (on the humanoid's skeleton, the slot's frame count at the
        policy rate): :meth:`Reference.replace_clip` and what the env derived from that clip (its sink height;
        the phase table and the sampling segments depend only on the frame count, which stays). Worlds on
        the slot read the new clip from their next observation on; put them on it with :meth:`reset_one`."""
        self.ref.replace_clip(slot, motion)
        self._sink_height[slot] = self.ref.clip_min_root[slot] - self.cfg.fall_height

    def horizon(self) -> Any:
        """Last reference frame each env's episode may reach."""
        cyclic = frames.lookup(self.ref.clip_cyclic, self.clip)
        return self.xp.where(cyclic, self.episode_start + self.cfg.episode_steps,
                             frames.lookup(self.ref.clip_frames, self.clip) - 1)

    def _draw_start(self, rng: np.random.Generator) -> tuple[int, int]:
        """(segment, start frame) of a random start: a segment by weight, then a frame in it uniformly."""
        weights = self.segment_weights
        segment = int(rng.choice(len(weights), p=weights / weights.sum())) if len(weights) > 1 else 0
        return segment, int(rng.integers(self.segment_first[segment], self.segment_last[segment] + 1))

    def _choose_start(self, i: int, start_frame: int | None = None, clip: int | None = None) -> tuple[int, int]:
        """(segment, start frame) of world ``i``'s next episode: ``start_frame`` of ``clip`` when given, else a
        random start from the world's generator."""
        if clip is not None or start_frame is not None:
            c = int(clip or 0)
            last = max(int(self.ref.clip_frames[c]) - 2, 0)
            start = int(np.clip(start_frame or 0, 0, last))
            return int(np.flatnonzero((self.segment_clip == c) & (self.segment_first <= start))[-1]), start
        if self.cfg.random_start:
            return self._draw_start(self.rngs[i])
        return 0, 0

    def reset_one(self, i: int, seed: int | None = None, start_frame: int | None = None,
                  clip: int | None = None) -> Any:
        """Start world ``i`` at ``start_frame`` of ``clip`` when given, else at a random start."""
        if seed is not None:
            self.rngs[i] = np.random.default_rng(seed)
        segment, start = self._choose_start(i, start_frame, clip)
        self.clip[i], self.segment[i] = int(self.segment_clip[segment]), segment
        self.episode_start[i] = self.t[i] = start
        world = slice(i, i + 1)  # rows of one world as views, not gathered copies
        qpos, qvel = self._start_state(self.t[world], self.clip[world])
        self.set_state(i, qpos[0], qvel[0])
        self._residual[i] = 0.0
        return self._observation(world)[0]

    def reset_many(self, ids: np.ndarray) -> Any:
        """``reset_one(i)`` for every world of ``ids`` (sorted, unique: each draws its random start from its
        own generator, as there), with one state write and one observation computation for all of them;
        returns their observations [len(ids), obs_dim]. The rollout runner resets the worlds that finished
        a step this way: a reset costs about one observation of one world, whatever the number of worlds."""
        ids = np.asarray(ids, dtype=np.int64)
        starts = np.array([self._choose_start(i) for i in ids], dtype=np.int64).reshape(-1, 2)
        self.segment[ids], self.episode_start[ids] = starts[:, 0], starts[:, 1]
        self.clip[ids], self.t[ids] = self.segment_clip[starts[:, 0]], starts[:, 1]
        qpos, qvel = self._start_state(self.t[ids], self.clip[ids])
        self.physics.set_state(ids, qpos, qvel)
        self._residual[ids] = 0.0
        return self._observation(ids)

    def _start_state(self, start: Any, clip: Any) -> tuple[Any, Any]:
        """(qpos, qvel) [n, ...] of the reference at frames ``start`` of clips ``clip``, root offset added."""
        f, shift = self.ref.index(start, clip)
        qpos = frames.lookup(self.ref.qpos, f)
        return self.xp.concat([qpos[:, :3] + shift, qpos[:, 3:]], axis=1), frames.lookup(self.ref.qvel, f)

    def reset_done(self, done: Any, seed: int | None = None) -> Any:
        """The device path's resets: every world where ``done`` [N] (a bool tensor) starts anew, with no
        copy to the host and no branch on the data; returns the observations [N] of all worlds. Starts are
        drawn on the device (``random_start``: a segment by weight, then a frame in it uniformly) from
        :attr:`start_generator`, seeded with ``seed`` when given (the rollout runner's per-iteration
        seed). The numpy path draws the same way per world with its generator (:meth:`reset_one`)."""
        import torch  # the device path has torch tensors

        n, where = self.num_envs, self.array_device
        if seed is not None:
            self.start_generator = self._start_generator(seed)
        if self._device_segments is None:
            self._device_segments = [torch.as_tensor(table, device=where) for table in
                                     (self.segment_weights, self.segment_clip, self.segment_first, self.segment_last)]
        weights, segment_clip, segment_first, segment_last = self._device_segments
        if self.cfg.random_start:
            segment = torch.multinomial(weights, n, replacement=True, generator=self.start_generator)
            first, last = segment_first[segment], segment_last[segment]
            uniform = torch.rand(n, generator=self.start_generator, device=where, dtype=torch.float64)
            start = torch.minimum(first + (uniform * (last - first + 1)).long(), last)
        else:
            segment = start = torch.zeros(n, dtype=torch.int64, device=where)
        clip = segment_clip[segment]
        for name, value in (("clip", clip), ("segment", segment), ("episode_start", start), ("t", start)):
            setattr(self, name, torch.where(done, value, getattr(self, name)))
        qpos, qvel = self._start_state(start, clip)
        self.physics.reset_where(done, qpos, qvel)
        self._residual = torch.where(done[:, None], 0.0, self._residual)
        return self.observe()

    def _start_generator(self, seed: int) -> Any:
        import torch

        return torch.Generator(device=self.array_device).manual_seed(int(seed))

    def set_state(self, i: int, qpos: Any, qvel: Any) -> None:
        """Put world ``i`` at (qpos, qvel) (resets, or perturbations in evaluation)."""
        self.physics.set_state(np.array([i]), qpos, qvel)

    def step_batch(self, actions: Any):
        cfg, phys, ref, xp = self.cfg, self.physics, self.ref, self.xp
        actions = xp.reshape(xp.asarray(actions, dtype=self.dtype, device=self.t.device), (self.num_envs, -1))
        f, shift = ref.index(self.t + 1, self.clip)  # the reference frame this step moves to
        target = actions[:, : self.num_hinges]
        self._target = target + frames.lookup(ref.qpos, f)[:, 7:] if cfg.residual_action else target
        self._residual = actions[:, self.num_hinges:]
        if not cfg.stable_pd:
            phys.ctrl[:] = self._target
        if cfg.rfc == "implicit":
            phys.qfrc_applied[:, :6] = implicit_residual_wrench(self._residual, phys.qpos[:, 3:7],
                                                                cfg.residual_force_scale)
        elif cfg.rfc == "explicit":
            phys.xfrc_applied[:, self.explicit_ids] = self._explicit_wrench()
        unstable = phys.step(cfg.substeps)
        self.t += 1
        with np.errstate(invalid="ignore", over="ignore"):
            sim = SimState.of(phys, slice(None))
            reward, info = self._reward(sim, f, shift)
            obs = self._observation(slice(None), sim)
            fallen = self._fallen(f) if cfg.contact_termination else xp.zeros_like(unstable)
        sunk = phys.qpos[:, 2] < frames.lookup(self._sink_height, self.clip)
        at_horizon = self.t >= self.horizon()
        clip_end = at_horizon & ~frames.lookup(ref.clip_cyclic, self.clip)
        terminated = unstable | fallen | (info["joint_error"] > cfg.max_joint_error) | sunk | clip_end
        truncated = ~terminated & at_horizon
        obs, reward = frames.zero_rows(obs, unstable), frames.zero_rows(reward, unstable)
        flag = self.dtype  # float64 in numpy, the physics' float32 on the device
        info["sim_unstable"] = frames.cast(unstable, flag)
        info["clip_end"] = frames.cast(clip_end & ~unstable, flag)
        info["track/clip"] = frames.cast(self.clip, flag)
        info["track/segment"] = frames.cast(self.segment, flag)
        info["track/failed"] = frames.cast(terminated & ~(clip_end & ~unstable), flag)
        return obs, reward, terminated, truncated, info

    def _explicit_wrench(self) -> Any:
        """World-frame (force, torque about the center of mass) [N, M, 6] of the explicit residual forces."""
        phys, cfg = self.physics, self.cfg
        action = self._residual.reshape(self.num_envs, -1, 6)
        quat = phys.xquat[:, self.explicit_ids]
        point = phys.xpos[:, self.explicit_ids] + frames.rotate(quat, action[..., :3] * cfg.contact_point_scale)
        force = frames.rotate(quat, action[..., 3:] * cfg.residual_force_scale)
        torque = frames.cross(point - phys.xipos[:, self.explicit_ids], force)
        return self.xp.concat([force, torque], axis=-1)

    def _stable_pd_substep(self, i: int, data: mujoco.MjData) -> None:
        """Stable PD torques added to the residual forces already in ``qfrc_applied`` (per substep)."""
        h = self.humanoid
        data.qfrc_applied[:] = self.physics.qfrc_applied[i]
        data.qfrc_applied[6:] += stable_pd_torque(self.model, data, self._target[i], h.kp, h.kd, h.torque_limit)

    def _fallen(self, f: Any = None) -> Any:
        """A non-foot body on the floor where the reference (rows ``f``, by default those of the current
        frames) holds that bone clear of it."""
        f = self.ref.index(self.t, self.clip)[0] if f is None else f
        touching = self.physics.sensordata > 0  # one 'found' count per body of fall_joints
        low = frames.gather(frames.lookup(self.ref.bone_low, f), self.fall_joints, axis=1)
        clear = low > self.cfg.contact_allowance
        return self.xp.any(touching & clear, axis=1)

    # -- features ---------------------------------------------------------------------------------------
    def observe(self) -> Any:
        """Observations [N, obs_dim] of the current states."""
        return self._observation()

    def _observation(self, rows: Any = slice(None), sim: SimState | None = None) -> Any:
        sim = SimState.of(self.physics, rows) if sim is None else sim
        if self.tracking:
            return self._tracking_observation(rows, sim)
        ref, xp = self.ref, self.xp
        f_next, shift = ref.index(self.t[rows] + 1, self.clip[rows])
        rq, rv, heading, tilt, lin_vel = (frames.lookup(table, f_next) for table in (
            ref.qpos, ref.qvel, ref.heading, ref.root_tilt, ref.root_lin_vel))
        dheading = heading - sim.heading
        parts = [
            *sim.features(),
            rq[:, 7:] - sim.qpos[:, 7:], rq[:, 2:3], tilt,
            frames.turn(rq[:, :3] + shift - sim.qpos[:, :3], sim.cos, sim.sin),
            lin_vel, rv[:, 3:6], xp.sin(dheading)[:, None], xp.cos(dheading)[:, None],
        ]
        if self.cfg.phase_obs:
            parts.append(frames.lookup(self._phase, f_next))
        return self._float32(parts)

    def _float32(self, parts: list[Any]) -> Any:
        """The observation parts [n, ...] side by side, as float32."""
        return frames.concat_as(parts, axis=1, dtype=self.xp.float32)

    def _tracking_observation(self, rows: Any, sim: SimState) -> Any:
        """Simulated state and offsets to the next reference frames ``future_frames``, heading frame."""
        ref, phys, xp = self.ref, self.physics, self.xp
        n = len(sim.qpos)
        pos, quat = phys.xpos[rows][:, self.bodies], phys.xquat[rows][:, self.bodies]
        vel = body_velocities(phys, self.bodies, int(self.body_ids[0]), rows)
        f, shift = ref.index(self.t[rows][:, None] + self.future, self.clip[rows][:, None])  # [n, K]
        cos, sin = sim.cos[:, None, None], sim.sin[:, None, None]
        offset_pos = frames.turn(ref.body_pos[f] + shift[:, :, None] - pos[:, None], cos, sin)
        offset_rot = frames.conj_mul(quat[:, None], ref.body_quat[f])
        offset_rot = offset_rot * frames.positive_w(offset_rot)
        offset_vel = frames.turn(ref.body_vel[f] - vel[:, None], cos, sin)
        parts = [
            *sim.features(),
            frames.turn(pos[:, 1:] - pos[:, :1], cos[:, 0], sin[:, 0]).reshape(n, -1),
            frames.turn(vel, cos[:, 0], sin[:, 0]).reshape(n, -1),
            xp.concat([offset_pos, offset_rot, offset_vel], axis=-1).reshape(n, -1),
        ]
        return self._float32(parts)

    def _reward(self, sim: SimState, f: Any, shift: Any) -> tuple[Any, dict[str, Any]]:
        """Reward and info of every world at reference rows ``f`` (root offsets ``shift``)."""
        ref, k, phys = self.ref, self.cfg.reward, self.physics
        qpos, qvel = sim.qpos, sim.qvel
        pos, quat = phys.xpos[:, self.bodies], phys.xquat[:, self.bodies]
        # the reference rows of every world (take: faster than fancy indexing on these small arrays)
        rq, rv, ref_local, ref_ee, ref_tilt, ref_lin_vel, ref_pos = (frames.lookup(table, f) for table in (
            ref.qpos, ref.qvel, ref.local_quat, ref.ee_local, ref.root_tilt, ref.root_lin_vel, ref.body_pos))
        local = frames.local_quats(quat, self.parent_index)
        ee = frames.turn(frames.gather(pos, self.ee_index, axis=1) - pos[:, :1], sim.cos[:, None], sim.sin[:, None])
        terms = {
            "pose": pose_reward(frames.angle_between(local, ref_local), self.body_pose_weight, k.k_pose),
            "ee": end_effector_reward(ee - ref_ee, k.k_ee),
            "root_pose": root_pose_reward(qpos[:, 2] - rq[:, 2], frames.angle_between(sim.tilt, ref_tilt),
                                          k.k_root_height, k.k_root_quat),
            "root_vel": root_velocity_reward(sim.lin_vel - ref_lin_vel, qvel[:, 3:6] - rv[:, 3:6],
                                             k.k_root_lin, k.k_root_ang),
            "root_pos": root_position_reward(qpos[:, :3] - (rq[:, :3] + shift), k.k_root_pos),
        }
        if self.weights["vel"] > 0:
            terms["vel"] = velocity_reward(qvel[:, 6:] - rv[:, 6:], k.k_vel)
        if self.cfg.rfc == "implicit":
            terms["residual"] = residual_reward(self._residual, self.k_residual)
        elif self.cfg.rfc == "explicit":
            per_body = self._residual.reshape(self.num_envs, -1, 6)
            terms["residual"] = residual_reward(per_body[..., 3:].reshape(self.num_envs, -1), self.k_residual)
            terms["contact_point"] = residual_reward(per_body[..., :3].reshape(self.num_envs, -1),
                                                     k.k_contact_point)
        if self._imitation_row is None:
            reward, imitation = self._reward_mean(terms), self._imitation_mean(terms)
        else:
            sums = self._reward_mean.partial_sums(terms)
            reward = sums[-1] / self._reward_mean.total
            imitation = sums[self._imitation_row] / self._imitation_mean.total
        info = {f"reward/{name}": value for name, value in terms.items()}
        info["reward/imitation"] = imitation
        info["joint_error"] = frames.total(norm(pos - (ref_pos + shift[:, None])), axis=-1) / pos.shape[1]
        info.update(self._residual_magnitudes())
        return reward, info

    def _residual_magnitudes(self) -> dict[str, Any]:
        """Residual force (N) and torque (N m) per world: the root wrench (implicit), or the sum over bodies of
        the forces and of their torques about the root (explicit)."""
        n, scale, xp = self.num_envs, self.cfg.residual_force_scale, self.xp
        if self.cfg.rfc == "none":
            zeros = xp.zeros(n, dtype=self.dtype, device=self.t.device)
            return {"residual_force": zeros, "residual_torque": zeros}
        if self.cfg.rfc == "implicit":
            return {"residual_force": norm(self._residual[:, :3]) * scale,
                    "residual_torque": norm(self._residual[:, 3:6]) * scale}
        phys = self.physics
        wrench = phys.xfrc_applied[:, self.explicit_ids]
        lever = phys.xipos[:, self.explicit_ids] - phys.xpos[:, self.body_ids[0]][:, None]
        about_root = wrench[..., 3:] + frames.cross(lever, wrench[..., :3])
        return {"residual_force": norm(wrench[..., :3]).sum(-1), "residual_torque": norm(about_root).sum(-1)}

    def body_positions(self, i: int = 0) -> Any:
        return self.xp.asarray(self.physics.xpos[i, self.body_ids], copy=True)

    def reference_positions(self, i: int = 0) -> Any:
        f, shift = self.ref.index(self.t[i:i + 1], self.clip[i:i + 1])
        return self.ref.body_pos[f[0]] + shift[0]

    def reference_qpos(self, i: int = 0) -> Any:
        return self._start_state(self.t[i:i + 1], self.clip[i:i + 1])[0][0]

    def close(self) -> None:
        pass


class ImitationEnv(gym.Env):
    """One imitation env with the gymnasium API (a :class:`ImitationVecEnv` of one world).

    ``reset(options={"start_frame": k, "clip": c})`` starts at reference frame k (of clip c of a library)
    instead of a random start.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}

    def __init__(self, cfg: ImitationConfig = ImitationConfig(), render_mode: str | None = None,
                 motions: Sequence[Motion] | None = None):
        self.vec = ImitationVecEnv(cfg, 1, motions, host_arrays=True)  # the gym API is numpy's
        self.cfg = cfg
        self.render_mode = render_mode
        self.action_space = self.vec.action_space
        self.observation_space = self.vec.observation_space

    @property
    def model(self) -> mujoco.MjModel:
        return self.vec.model

    @property
    def qpos(self) -> np.ndarray:
        return self.vec.physics.qpos[0]

    @property
    def qvel(self) -> np.ndarray:
        return self.vec.physics.qvel[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        return self.vec.reset_one(0, seed, options.get("start_frame"), options.get("clip")), {}

    def step(self, action: np.ndarray):
        obs, reward, term, trunc, info = self.vec.step_batch(np.asarray(action)[None])
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), {k: float(v[0]) for k, v in info.items()}

    def render(self):
        from anima.render import Renderer

        if not hasattr(self, "_renderer"):
            self._renderer = Renderer(self.model)
        data = self.vec.physics.data(0)
        mujoco.mj_forward(self.model, data)
        return self._renderer.render(data)

    def close(self) -> None:
        if hasattr(self, "_renderer"):
            self._renderer.close()
            del self._renderer
