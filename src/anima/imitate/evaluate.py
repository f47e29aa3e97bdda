"""Evaluate an imitation policy: run it with its mean action from the clip's first frame and compare
the simulated joints with the reference (metrics defined in :mod:`anima.metrics.imitation`)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from anima.imitate.config import ImitateConfig
from anima.metrics.imitation import acceleration_error_mm, imitation_success, mpjpe_global_mm, mpjpe_mm
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import ImitationEnv


@dataclass
class Episode:
    sim_positions: np.ndarray  # [T, J, 3]
    ref_positions: np.ndarray  # [T, J, 3]
    sim_qpos: np.ndarray  # [T, nq]
    ref_qpos: np.ndarray  # [T, nq]
    imitation_return: float
    residual_force: float  # mean N
    fell: bool
    unstable: bool
    expected_frames: int


def run_episode(policy: GaussianMLPPolicy, env: ImitationEnv, qvel_noise: float = 0.0, seed: int = 0) -> Episode:
    """One deterministic episode from frame 0 (optionally with noisy initial joint velocities)."""
    obs, _ = env.reset(seed=seed, options={"start_frame": 0})
    if qvel_noise > 0:
        env.data.qvel[6:] += np.random.default_rng(seed).normal(0.0, qvel_noise, env.model.nv - 6)
        mujoco.mj_forward(env.model, env.data)
        obs = env.vec.observe()[0]
    vec = env.vec
    sim, ref, sim_q, ref_q = [vec.body_positions().copy()], [vec.reference_positions().copy()], [], []
    sim_q.append(env.data.qpos.copy())
    ref_q.append(_ref_qpos(vec))
    ret, forces, fell, unstable = 0.0, [], False, False
    while True:
        with torch.no_grad():
            action = policy.mean_action(obs[None]).numpy()[0]
        action = np.clip(action, env.action_space.low, env.action_space.high)
        obs, _, term, trunc, info = env.step(action)
        if info.get("sim_unstable"):
            unstable = fell = True
            break
        ret += info["reward/imitation"]
        forces.append(info["residual_force"])
        sim.append(vec.body_positions().copy())
        ref.append(vec.reference_positions().copy())
        sim_q.append(env.data.qpos.copy())
        ref_q.append(_ref_qpos(vec))
        if term:
            fell = True
            break
        if trunc:
            break
    expected = int(vec.horizon()[0] - vec.episode_start[0]) + 1
    return Episode(np.array(sim), np.array(ref), np.array(sim_q), np.array(ref_q), ret,
                   float(np.mean(forces)) if forces else 0.0, fell, unstable, expected)


def _ref_qpos(vec) -> np.ndarray:
    f, shift = vec.ref.index(vec.t[:1])
    q = vec.ref.qpos[f[0]].copy()
    q[:3] += shift[0]
    return q


def evaluate(cfg: ImitateConfig, policy: GaussianMLPPolicy, episodes: int = 1, qvel_noise: float = 0.1,
             seed: int = 0) -> dict:
    """Metrics averaged over episodes. Episode 0 is the plain deterministic one; episodes 1.. start
    with Gaussian noise (``qvel_noise`` rad/s) on the joint velocities, so the success rate says how
    robust the tracking is rather than repeating one deterministic outcome."""
    env = ImitationEnv(cfg.env_config())
    results = [run_episode(policy, env, qvel_noise if k else 0.0, seed + k) for k in range(episodes)]
    env.close()
    per = [{
        "mpjpe_mm": mpjpe_mm(e.sim_positions, e.ref_positions),
        "mpjpe_global_mm": mpjpe_global_mm(e.sim_positions, e.ref_positions),
        "accel_err": acceleration_error_mm(e.sim_positions, e.ref_positions),
        "success_rate": float(imitation_success(e.sim_positions, e.ref_positions, e.fell, e.expected_frames)),
        "return": e.imitation_return,
        "residual_force_n": e.residual_force,
        "frames": float(len(e.sim_positions)),
        "sim_unstable": float(e.unstable),
    } for e in results]
    out = {key: float(np.mean([p[key] for p in per])) for key in per[0]}
    out["episodes"] = episodes
    out["clip_frames"] = results[0].expected_frames
    return out
