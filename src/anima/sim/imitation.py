"""Humanoid motion imitation with residual force control, as a gymnasium environment.

One policy step = ``substeps`` MuJoCo steps (450 Hz physics, 30 Hz policy by default) in a single
``mj_step`` call. The action is PD targets for every hinge (residual on the next reference pose by
default, the thesis's AddAct) followed by the residual-force action of the chosen RFC mode:

- ``none``: nothing (the DeepMimic baseline),
- ``implicit``: 6 numbers, a root wrench of up to ``residual_force_scale`` N / N m per unit,
- ``explicit``: 6 numbers per body in ``explicit_bodies`` (contact point, force; body frame).

Observation (all heading-frame, so it does not depend on where the humanoid faces): root height, root
tilt quaternion, hinge angles, root linear and angular velocity, hinge velocities, the phase (sin, cos),
and the next reference frame: hinge-angle differences, root height, root tilt, root position offset,
root velocities.

``ImitationVecEnv`` steps N worlds of one model and computes observations and rewards with array
operations over all of them, so the Python cost per world shrinks as N grows while physics stays one
``mj_step`` call per world; ``ImitationEnv`` is the same env as a plain gymnasium env (N = 1).

Episodes start at a random reference frame (reference-state initialization) and end when a body other
than the feet touches the ground while its reference bone is higher than ``contact_allowance`` (a fall;
hands may touch in a cartwheel because the reference puts them there), when the mean joint position
error exceeds ``max_joint_error`` (a fall or drift), when the root drops ``fall_height`` below
the clip's lowest root height, or when the simulation blows up (``info["sim_unstable"]``: non-finite or
runaway velocities, or MuJoCo's own bad-acceleration reset). They are
truncated at the clip's end (non-cyclic) or after ``episode_steps`` (cyclic clips loop).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from anima.config import option
from anima.humanoid import HumanoidConfig, build_humanoid, load_preset, retarget
from anima.motion import load_motion
from anima.paths import MOCAP_ASSETS
from anima.sim import frames
from anima.sim.control import apply_explicit_residual_forces, implicit_residual_wrench, stable_pd_torque
from anima.sim.reference import build_reference
from anima.sim.rewards import (
    IMITATION_TERMS,
    RewardConfig,
    combine,
    end_effector_reward,
    pose_reward,
    residual_reward,
    root_pose_reward,
    root_velocity_reward,
    term_weights,
    velocity_reward,
)

RFC_MODES = ("none", "implicit", "explicit")
BAD_QACC = mujoco.mjtWarning.mjWARN_BADQACC
END_EFFECTOR_PATTERN = re.compile(r"foot|ankle|wrist|hand|head", re.IGNORECASE)
FOOT_PATTERN = re.compile(r"foot|ankle|toe", re.IGNORECASE)
DEFAULT_CLIP = str(MOCAP_ASSETS / "02_01.amc")
DEFAULT_SKELETON = str(MOCAP_ASSETS / "08.asf")



@dataclass(frozen=True)
class ImitationConfig:
    clip: str = option(DEFAULT_CLIP, "motion clip (ASF/AMC, BVH, DeepMimic)")
    skeleton: str = option("", "skeleton file for an AMC clip (default: found next to it, else subject 08)")
    humanoid: str = option("cmu08", "humanoid preset the clip is retargeted onto")
    start_frame: int = option(0, "first frame of the clip to use (source frame rate)")
    end_frame: int = option(0, "one past the last frame to use (0 = to the end)")
    sim_hz: float = option(450.0, "physics rate")
    policy_hz: float = option(30.0, "policy rate (the reference is resampled to it)")
    rfc: str = option("implicit", "residual forces: none, implicit or explicit")
    residual_force_scale: float = option(100.0, "newtons (and N m) per unit of residual action")
    explicit_bodies: tuple[str, ...] = option((), "bodies for explicit residual forces (default: root and feet)")
    contact_point_scale: float = option(0.2, "meters per unit of explicit contact-point action")
    residual_action: bool = option(True, "actions are offsets from the next reference pose (AddAct)")
    stable_pd: bool = option(False, "stable PD in Python per substep instead of MuJoCo's implicit PD")
    gain_scale: float = option(1.0, "multiplier on every PD gain")
    episode_steps: int = option(200, "episode length of cyclic clips (non-cyclic clips end with the clip)")
    max_joint_error: float = option(0.5, "end the episode when the mean joint error exceeds this (m)")
    contact_termination: bool = option(True, "end the episode when a body other than the feet touches the ground "
                                         "where the reference keeps it above contact_allowance")
    contact_allowance: float = option(0.2, "reference bones lower than this (m) may touch the ground (hands in a "
                                       "cartwheel)")
    fall_height: float = option(0.3, "end the episode when the root is this far below the clip's lowest root (m)")
    ground_clearance: float = option(0.0, "lowest joint of the reference above the floor (m)")
    random_start: bool = option(True, "reference-state initialization at a random frame")
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        from anima.errors import ConfigError

        problems = []
        if self.rfc not in RFC_MODES:
            problems.append(f"rfc must be one of {RFC_MODES}, not {self.rfc!r}")
        if self.sim_hz <= 0 or self.policy_hz <= 0 or abs(self.sim_hz / self.policy_hz - round(self.sim_hz /
                                                                                           self.policy_hz)) > 1e-6:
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


class ImitationVecEnv:
    """N imitation envs sharing one model; the batched-env protocol of :class:`anima.rl.rollout.BatchedEnvFn`."""

    def __init__(self, cfg: ImitationConfig = ImitationConfig(), num_envs: int = 1):
        self.cfg = cfg
        self.num_envs = num_envs
        skeleton = load_preset(cfg.humanoid)
        source = load_motion(cfg.clip, skeleton=cfg.skeleton or None)
        if cfg.start_frame or cfg.end_frame:
            source = source.slice(cfg.start_frame, cfg.end_frame or None)
        motion = retarget(source, skeleton)
        hcfg = HumanoidConfig(timestep=1.0 / cfg.sim_hz, actuators=not cfg.stable_pd, gain_scale=cfg.gain_scale)
        self.humanoid = build_humanoid(skeleton, hcfg)
        self.model = self.humanoid.model
        self.datas = [mujoco.MjData(self.model) for _ in range(num_envs)]
        names = skeleton.names
        self.parent_index = skeleton.parents
        self.ee_index = np.array([i for i, n in enumerate(names) if END_EFFECTOR_PATTERN.search(n)])
        self.ref = build_reference(motion, self.model, self.humanoid.body_ids, self.parent_index, self.ee_index,
                                   cfg.policy_hz, cfg.ground_clearance)
        self.num_hinges = skeleton.num_dofs
        self.geom_joint = np.full(self.model.ngeom, -1)
        for j, body in enumerate(self.humanoid.body_ids):
            self.geom_joint[self.model.geom_bodyid == body] = j
        self.is_foot = np.array([bool(FOOT_PATTERN.search(n)) for n in names])
        self.nonfoot_geom = np.zeros(self.model.ngeom, bool)  # bodies whose ground contact may be a fall
        self.nonfoot_geom[self.geom_joint >= 0] = ~self.is_foot[self.geom_joint[self.geom_joint >= 0]]
        self.body_pose_weight = np.array([cfg.reward.foot_pose_weight if FOOT_PATTERN.search(n) else 1.0
                                          for n in names[1:]])
        self.weights = term_weights(cfg.reward, cfg.rfc)
        self.explicit_ids = self._explicit_bodies(names)
        self.num_residual = {"none": 0, "implicit": 6, "explicit": 6 * len(self.explicit_ids)}[cfg.rfc]
        low = np.concatenate([np.full(self.num_hinges, -np.pi), np.full(self.num_residual, -1.0)])
        self.action_space = gym.spaces.Box(low.astype(np.float32), -low.astype(np.float32), dtype=np.float32)
        self.t = np.zeros(num_envs, dtype=np.int64)
        self.episode_start = np.zeros(num_envs, dtype=np.int64)
        self.rngs = [np.random.default_rng(i) for i in range(num_envs)]
        self._residual = np.zeros((num_envs, self.num_residual))
        for i in range(num_envs):
            self.reset_one(i, seed=i)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=self.observe().shape[1:],
                                                dtype=np.float32)

    def _explicit_bodies(self, names: list[str]) -> np.ndarray:
        if self.cfg.rfc != "explicit":
            return np.zeros(0, dtype=int)
        chosen = self.cfg.explicit_bodies or tuple(
            [names[0]] + [n for n in names if re.search(r"foot|ankle", n, re.IGNORECASE)])
        return np.array([self.humanoid.body_id(n) for n in chosen])

    # -- episodes ---------------------------------------------------------------------------------------
    def horizon(self) -> np.ndarray:
        """Last reference frame each env's episode may reach."""
        if self.ref.cyclic:
            return self.episode_start + self.cfg.episode_steps
        return np.full(self.num_envs, self.ref.num_frames - 1)

    def reset_one(self, i: int, seed: int | None = None, start_frame: int | None = None) -> np.ndarray:
        if seed is not None:
            self.rngs[i] = np.random.default_rng(seed)
        last = max(self.ref.num_frames - 2, 0)
        if start_frame is not None:
            start = int(np.clip(start_frame, 0, last))
        else:
            start = int(self.rngs[i].integers(0, last + 1)) if self.cfg.random_start else 0
        self.episode_start[i] = self.t[i] = start
        f, shift = self.ref.index(np.array([start]))
        d = self.datas[i]
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = self.ref.qpos[f[0]]
        d.qpos[:3] += shift[0]
        d.qvel[:] = self.ref.qvel[f[0]]
        mujoco.mj_forward(self.model, d)
        self._residual[i] = 0.0
        rows = np.array([i])
        return self._observation(self._state(rows), self.t[rows])[0]

    def step_batch(self, actions: np.ndarray):
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        m, cfg = self.model, self.cfg
        f_next, _ = self.ref.index(self.t + 1)
        target = actions[:, : self.num_hinges]
        if cfg.residual_action:
            target = target + self.ref.qpos[f_next, 7:]
        self._residual = actions[:, self.num_hinges:]
        if cfg.rfc == "implicit":
            root_quat = np.stack([d.qpos[3:7] for d in self.datas])
            wrench = implicit_residual_wrench(self._residual, root_quat, cfg.residual_force_scale)
        resets = np.zeros(self.num_envs, bool)
        fallen = np.zeros(self.num_envs, bool)
        for i, d in enumerate(self.datas):
            bad_before = d.warning[BAD_QACC].number
            d.qfrc_applied[:] = 0.0
            if cfg.rfc == "implicit":
                d.qfrc_applied[:6] = wrench[i]
            elif cfg.rfc == "explicit":
                apply_explicit_residual_forces(m, d, self.explicit_ids, self._residual[i].reshape(-1, 6),
                                               cfg.residual_force_scale, cfg.contact_point_scale)
            if cfg.stable_pd:
                self._step_stable_pd(d, target[i])
            else:
                d.ctrl[:] = target[i]
                mujoco.mj_step(m, d, nstep=cfg.substeps)
            resets[i] = d.warning[BAD_QACC].number > bad_before  # MuJoCo reset the state after a blow-up
            if cfg.contact_termination and d.ncon:
                fallen[i] = self._bad_contact(d, f_next[i])  # the frame the step lands on
            mujoco.mj_kinematics(m, d)
        self.t += 1
        with np.errstate(invalid="ignore", over="ignore"):
            state = self._state()
            qpos, qvel = state[0], state[1]
            unstable = resets | ~(np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1)) | (np.abs(qvel).max(1) > 1e3)
            reward, info = self._reward(state)
            obs = self._observation(state, self.t)
        err = info["joint_error"]
        sunk = qpos[:, 2] < self.ref.min_root_height - cfg.fall_height
        terminated = unstable | fallen | (err > cfg.max_joint_error) | sunk
        truncated = ~terminated & (self.t >= self.horizon())
        if unstable.any():
            obs[unstable], reward[unstable] = 0.0, 0.0
        info["sim_unstable"] = unstable.astype(float)
        return obs, reward, terminated, truncated, info

    def _bad_contact(self, d: mujoco.MjData, frame: int) -> bool:
        """A non-foot body on the ground where the reference holds that bone clear of it."""
        geoms = d.contact.geom[: d.ncon]
        if not self.nonfoot_geom[geoms].any():  # the common case: only feet on the ground
            return False
        joints = self.geom_joint[geoms].max(axis=1)  # the floor maps to -1
        joints = joints[joints >= 0]
        return bool(np.any(~self.is_foot[joints] & (self.ref.bone_low[frame, joints] > self.cfg.contact_allowance)))

    def _step_stable_pd(self, d: mujoco.MjData, target: np.ndarray) -> None:
        h, root_force = self.humanoid, d.qfrc_applied[:6].copy()
        for _ in range(self.cfg.substeps):
            d.qfrc_applied[6:] = stable_pd_torque(self.model, d, target, h.kp, h.kd, h.torque_limit)
            d.qfrc_applied[:6] = root_force
            mujoco.mj_step(self.model, d)

    # -- features ---------------------------------------------------------------------------------------
    def _state(self, rows: np.ndarray | None = None):
        datas = self.datas if rows is None else [self.datas[i] for i in rows]
        ids = self.humanoid.body_ids
        qpos = np.stack([d.qpos for d in datas])
        qvel = np.stack([d.qvel for d in datas])
        pos = np.stack([d.xpos[ids] for d in datas])
        quat = np.stack([d.xquat[ids] for d in datas])
        return qpos, qvel, pos, quat

    def observe(self) -> np.ndarray:
        """Observations [N, obs_dim] of the current states."""
        return self._observation(self._state(), self.t)

    def _observation(self, state: tuple, t: np.ndarray) -> np.ndarray:
        ref = self.ref
        qpos, qvel, _, _ = state
        heading = frames.yaw(qpos[:, 3:7])
        f_next, shift = ref.index(t + 1)
        rq, rv = ref.qpos[f_next], ref.qvel[f_next]
        phase = 2 * np.pi * (f_next / max(ref.num_frames - 1, 1))
        parts = (
            qpos[:, 2:3], frames.dehead(qpos[:, 3:7]), qpos[:, 7:],
            frames.to_heading(qvel[:, :3], heading), qvel[:, 3:6], qvel[:, 6:],
            np.sin(phase)[:, None], np.cos(phase)[:, None],
            rq[:, 7:] - qpos[:, 7:], rq[:, 2:3], ref.root_tilt[f_next],
            frames.to_heading(rq[:, :3] + shift - qpos[:, :3], heading),
            ref.root_lin_vel[f_next], rv[:, 3:6],
        )
        return np.concatenate(parts, axis=1).astype(np.float32)

    def _reward(self, state: tuple) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        ref, k = self.ref, self.cfg.reward
        f, shift = ref.index(self.t)
        qpos, qvel, pos, quat = state
        rq, rv = ref.qpos[f], ref.qvel[f]
        heading = frames.yaw(qpos[:, 3:7])
        local = frames.local_quats(quat, self.parent_index)
        ee = frames.to_heading(pos[:, self.ee_index] - pos[:, :1], heading[:, None])
        terms = {
            "pose": pose_reward(frames.angle_between(local, ref.local_quat[f]), self.body_pose_weight, k.k_pose),
            "vel": velocity_reward(qvel[:, 6:] - rv[:, 6:], k.k_vel),
            "ee": end_effector_reward(ee - ref.ee_local[f], k.k_ee),
            "root_pose": root_pose_reward(qpos[:, 2] - rq[:, 2],
                                          frames.angle_between(frames.dehead(qpos[:, 3:7]), ref.root_tilt[f]),
                                          k.k_root_height, k.k_root_quat),
            "root_vel": root_velocity_reward(frames.to_heading(qvel[:, :3], heading) - ref.root_lin_vel[f],
                                             qvel[:, 3:6] - rv[:, 3:6], k.k_root_lin, k.k_root_ang),
        }
        if self.cfg.rfc == "implicit":
            terms["residual"] = residual_reward(self._residual, k.k_residual)
        elif self.cfg.rfc == "explicit":
            per_body = self._residual.reshape(self.num_envs, -1, 6)
            terms["residual"] = residual_reward(per_body[..., 3:].reshape(self.num_envs, -1), k.k_residual)
            terms["contact_point"] = residual_reward(per_body[..., :3].reshape(self.num_envs, -1),
                                                     k.k_contact_point)
        reward = combine(terms, self.weights)
        info = {f"reward/{name}": value for name, value in terms.items()}
        info["reward/imitation"] = combine({n: terms[n] for n in IMITATION_TERMS}, self.weights)
        err = pos - (ref.body_pos[f] + shift[:, None])
        info["joint_error"] = np.mean(np.sqrt(np.sum(err * err, axis=-1)), axis=-1)
        info["residual_force"] = self._residual_force_newtons()
        return reward, info

    def _residual_force_newtons(self) -> np.ndarray:
        """Magnitude of the residual force (N): the root force (implicit) or the sum over bodies (explicit)."""
        if self.cfg.rfc == "none":
            return np.zeros(self.num_envs)
        forces = self._residual.reshape(self.num_envs, -1, 6)[..., 3:] if self.cfg.rfc == "explicit" else \
            self._residual[:, None, :3]
        return np.linalg.norm(forces, axis=-1).sum(-1) * self.cfg.residual_force_scale

    def body_positions(self, i: int = 0) -> np.ndarray:
        return self.datas[i].xpos[self.humanoid.body_ids]

    def reference_positions(self, i: int = 0) -> np.ndarray:
        f, shift = self.ref.index(self.t[i:i + 1])
        return self.ref.body_pos[f[0]] + shift[0]

    def close(self) -> None:
        pass


class ImitationEnv(gym.Env):
    """One imitation env with the gymnasium API (a :class:`ImitationVecEnv` of one world).

    ``reset(options={"start_frame": k})`` starts at reference frame k instead of a random one.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"]}

    def __init__(self, cfg: ImitationConfig = ImitationConfig(), render_mode: str | None = None):
        self.vec = ImitationVecEnv(cfg, 1)
        self.cfg = cfg
        self.render_mode = render_mode
        self.action_space = self.vec.action_space
        self.observation_space = self.vec.observation_space

    @property
    def model(self) -> mujoco.MjModel:
        return self.vec.model

    @property
    def data(self) -> mujoco.MjData:
        return self.vec.datas[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("start_frame")
        return self.vec.reset_one(0, seed, start), {}

    def step(self, action: np.ndarray):
        obs, reward, term, trunc, info = self.vec.step_batch(np.asarray(action)[None])
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), {k: float(v[0]) for k, v in info.items()}

    def render(self):
        from anima.render import Renderer

        if not hasattr(self, "_renderer"):
            self._renderer = Renderer(self.model)
        mujoco.mj_comPos(self.model, self.data)
        return self._renderer.render(self.data)

    def close(self) -> None:
        if hasattr(self, "_renderer"):
            self._renderer.close()
            del self._renderer
