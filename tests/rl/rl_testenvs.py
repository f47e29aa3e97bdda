"""Tiny envs for the rl tests (top-level classes, so 'spawn' workers can unpickle their factories)."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import torch

from anima.sim.frames import namespace

torch.set_num_threads(1)  # 2 shared cores: thread pools only contend in tests


def point_mass_spec(timestep: float = 0.02) -> mujoco.MjSpec:
    """A 1-kg sphere on a damped x-slider with a force motor (ctrl in [-1, 1], gear 5 N), via MjSpec."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    body = spec.worldbody.add_body(name="mass")
    body.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=2.0)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=1.0)
    spec.add_actuator(name="f", target="x", trntype=mujoco.mjtTrn.mjTRN_JOINT, gear=[5, 0, 0, 0, 0, 0])
    return spec


class PointMassEnv(gym.Env):
    """Drive the mass to a random goal in [-1, 1] m. obs = (x - goal, xdot), reward = -(x - goal)^2.

    ``horizon`` steps then truncation; terminated when |x - goal| > 3 m. A random policy scores about
    -0.7 per step; the optimum is near -0.05.
    """

    def __init__(self, horizon: int = 40, substeps: int = 2):
        self.model = point_mass_spec().compile()
        self.data = mujoco.MjData(self.model)
        self.horizon, self.substeps = horizon, substeps
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.goal, self.t = 0.0, 0

    def _obs(self) -> np.ndarray:
        return np.array([self.data.qpos[0] - self.goal, self.data.qvel[0]], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self.goal = float(self.np_random.uniform(-1, 1))
        self.data.qpos[0] = float(self.np_random.uniform(-0.2, 0.2))
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.data.ctrl[0] = float(np.asarray(action).reshape(-1)[0])
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        self.t += 1
        err = float(self.data.qpos[0] - self.goal)
        reward = -(err**2)
        terminated = abs(err) > 3.0
        truncated = self.t >= self.horizon
        return self._obs(), reward, terminated, truncated, {"reward/dist": -(err**2), "reward/ctrl": 0.0}


class NaNEnv(gym.Env):
    """Counts steps; emits a NaN observation at step ``nan_at``, an inf reward at ``inf_at`` and reports
    ``info["sim_unstable"]`` at ``unstable_at`` (step numbers within an episode, starting at 1)."""

    def __init__(self, nan_at: int = 3, inf_at: int = 5, unstable_at: int = 7, horizon: int = 10):
        self.nan_at, self.inf_at, self.unstable_at, self.horizon = nan_at, inf_at, unstable_at, horizon
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.t, self.episode = 0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.episode += 1
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        kind = self.episode % 3  # episode 1: NaN obs, 2: inf reward, 3: unstable flag, 4: NaN obs, ...
        obs = np.full(2, float(self.t), np.float32)
        reward, info = 1.0, {}
        if kind == 1 and self.t == self.nan_at:
            obs[0] = np.nan
        if kind == 2 and self.t == self.inf_at:
            reward = np.inf
        if kind == 0 and self.t == self.unstable_at:
            info["sim_unstable"] = True
        return obs, reward, False, self.t >= self.horizon, info


class Line:
    """Points on a line, batched, in numpy or on torch tensors: x += 0.5 a; reward -x^2 (NaN past 1.15,
    for the NaN guard); terminated past |x| > 1, truncated after 5 steps; every reset starts at x = 0."""

    episode_info_keys = ("position",)

    def __init__(self, num_envs: int, device: torch.device | None = None):
        self.num_envs, self.array_device = num_envs, device
        self.xp = namespace(torch.zeros(0)) if device is not None else np
        self.x = self.xp.zeros(num_envs, dtype=self.xp.float32, device=device)
        self.t = self.xp.zeros(num_envs, dtype=self.xp.float32, device=device)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def observe(self):
        return self.xp.stack([self.x, self.t / 5], axis=1)

    def reset_one(self, i: int, seed: int | None):
        self.x[i] = self.t[i] = 0.0
        return self.observe()[i]

    def reset_done(self, done, seed: int | None = None):
        self.x, self.t = self.xp.where(done, 0.0, self.x), self.xp.where(done, 0.0, self.t)
        return self.observe()

    def step_batch(self, actions):
        xp = self.xp
        self.x, self.t = self.x + 0.5 * actions[:, 0], self.t + 1
        reward = xp.where(xp.abs(self.x) > 1.15, float("nan"), -self.x * self.x)
        terminated = xp.abs(self.x) > 1
        info = {"reward/distance": xp.abs(self.x), "position": self.x, "sim_unstable": xp.zeros_like(self.x)}
        return self.observe(), reward, terminated, ~terminated & (self.t >= 5), info
