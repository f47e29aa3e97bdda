"""Evaluate an imitation policy: run it with its mean action from the clip's first frame and compare
the simulated joints with the reference (metrics defined in :mod:`anima.metrics.imitation`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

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
    residual_torque: float  # mean N m
    fell: bool
    unstable: bool
    expected_frames: int
    final_qvel: np.ndarray | None = None  # [nv] the simulated velocity at the last recorded frame


StopRule = Callable[[np.ndarray, GaussianMLPPolicy], bool]


def run_episode(policy: GaussianMLPPolicy, env: ImitationEnv, qvel_noise: float = 0.0, seed: int = 0,
                residual: bool = True, clip: int = 0, start_frame: int = 0, angle_residuals: bool = True,
                initial_state: tuple[np.ndarray, np.ndarray] | None = None,
                stop_when: StopRule | None = None) -> Episode:
    """One deterministic episode from ``start_frame`` (default the first) of ``clip`` (of the env's library).

    ``qvel_noise``: noisy initial joint velocities. ``initial_state``: (qpos, qvel) to start from instead of
    the reference's state at ``start_frame`` (to chain episodes). ``residual=False`` zeroes the residual-force
    part of every action: what the policy tracks without help. ``angle_residuals=False`` zeroes the residual
    target angles (PD straight to the reference). ``stop_when(observation, policy)``, checked after every
    step, ends the episode as a fall when it returns True (a fail-safe, e.g. on the value estimate)."""
    obs, _ = env.reset(seed=seed, options={"start_frame": start_frame, "clip": clip})
    vec = env.vec
    if initial_state is not None:
        vec.set_state(0, np.asarray(initial_state[0], dtype=np.float64), np.asarray(initial_state[1], dtype=np.float64))
        obs = vec.observe()[0]
    if qvel_noise > 0:
        qvel = env.qvel.copy()
        qvel[6:] += np.random.default_rng(seed).normal(0.0, qvel_noise, env.model.nv - 6)
        vec.set_state(0, env.qpos.copy(), qvel)
        obs = vec.observe()[0]
    sim, ref = [vec.body_positions()], [vec.reference_positions()]
    sim_q, ref_q = [env.qpos.copy()], [vec.reference_qpos()]
    ret, forces, torques, fell, unstable = 0.0, [], [], False, False
    while True:
        with torch.no_grad():
            action = policy.mean_action(obs[None]).numpy()[0]
        action = np.clip(action, env.action_space.low, env.action_space.high)
        if not residual:
            action[vec.num_hinges:] = 0.0
        if not angle_residuals:
            action[:vec.num_hinges] = 0.0
        obs, _, term, trunc, info = env.step(action)
        if info["sim_unstable"]:
            unstable = fell = True
            break
        ret += info["reward/imitation"]
        forces.append(info["residual_force"])
        torques.append(info["residual_torque"])
        sim.append(vec.body_positions())
        ref.append(vec.reference_positions())
        sim_q.append(env.qpos.copy())
        ref_q.append(vec.reference_qpos())
        if term:
            fell = not info["clip_end"]
            break
        if trunc:
            break
        if stop_when is not None and stop_when(obs, policy):
            fell = True
            break
    expected = int(vec.horizon()[0] - vec.episode_start[0]) + 1
    return Episode(np.array(sim), np.array(ref), np.array(sim_q), np.array(ref_q), ret,
                   float(np.mean(forces)) if forces else 0.0, float(np.mean(torques)) if torques else 0.0,
                   fell, unstable, expected, env.qvel.copy())


def body_weight_newtons(env: ImitationEnv) -> float:
    """The humanoid's weight m g (N), the natural unit of a residual force that holds it up."""
    return float(env.model.body_subtreemass[0] * np.linalg.norm(env.model.opt.gravity))


def evaluate(cfg: ImitateConfig, policy: GaussianMLPPolicy, episodes: int = 1, qvel_noise: float = 0.1,
             seed: int = 0) -> dict:
    """Metrics averaged over episodes. Episode 0 is the plain deterministic one; episodes 1.. start
    with Gaussian noise (``qvel_noise`` rad/s) on the joint velocities, so the success rate says how
    robust the tracking is rather than repeating one deterministic outcome. The same episodes are run
    again with the residual forces zeroed (``success_rate_no_residual``), so a body held up by residual
    forces is not mistaken for tracking."""
    env = ImitationEnv(cfg.env_config())
    results = [run_episode(policy, env, qvel_noise if k else 0.0, seed + k) for k in range(episodes)]
    unaided = [run_episode(policy, env, qvel_noise if k else 0.0, seed + k, residual=False) for k in range(episodes)]
    weight = body_weight_newtons(env)
    env.close()
    per = [{
        "mpjpe_mm": mpjpe_mm(e.sim_positions, e.ref_positions),
        "mpjpe_global_mm": mpjpe_global_mm(e.sim_positions, e.ref_positions),
        "accel_err": acceleration_error_mm(e.sim_positions, e.ref_positions),
        "success_rate": float(imitation_success(e.sim_positions, e.ref_positions, e.fell, e.expected_frames)),
        "success_rate_no_residual": float(imitation_success(u.sim_positions, u.ref_positions, u.fell,
                                                            u.expected_frames)),
        "return": e.imitation_return,
        "residual_force_n": e.residual_force,
        "residual_torque_nm": e.residual_torque,
        "residual_force_pct_weight": 100.0 * e.residual_force / weight,
        "frames": float(len(e.sim_positions)),
        "sim_unstable": float(e.unstable),
    } for e, u in zip(results, unaided, strict=True)]
    out = {key: float(np.mean([p[key] for p in per])) for key in per[0]}
    out["episodes"] = episodes
    out["clip_frames"] = results[0].expected_frames
    return out
