"""Follow one reference motion to its end with the universal tracker: what SimPoE, dual-policy synthesis and
egocentric pose do with a kinematic estimate or a generated motion.

The tracker runs with its mean action from the motion's first frame. When the humanoid falls (or the
simulation blows up), it is put back on the reference at the frame it fell and goes on, so the result has one
simulated state for every reference frame; the reset frames are listed, since a reset is a moment the
output is not physically continuous.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from anima.imitate.evaluate import Episode, StopRule, run_episode
from anima.motion import Motion
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import ImitationConfig, ImitationEnv


@dataclass
class FollowedMotion:
    sim_qpos: np.ndarray  # [T, nq] the simulated state at every reference frame
    sim_positions: np.ndarray  # [T, J, 3] simulated body positions (the env's tracked bodies), m
    ref_positions: np.ndarray  # [T, J, 3] the reference's body positions, m
    ref_qpos: np.ndarray  # [T, nq] the reference as MuJoCo qpos
    resets: list[int]  # reference frames at which the humanoid was put back on the reference
    residual_force_n: float  # mean residual force magnitude over the simulated steps, N
    final_qvel: np.ndarray  # [nv] the simulated velocity at the last frame (with sim_qpos[-1]: the state to go on from)

    @property
    def num_frames(self) -> int:
        return len(self.sim_qpos)


def _kept_frames(episode: Episode) -> int:
    """Frames of an episode that belong to the result. A fall's last frame is replaced by the reset to the
    reference there; a blown-up step was never recorded, so every recorded frame is kept."""
    recorded = len(episode.sim_qpos)
    return recorded - 1 if episode.fell and not episode.unstable else recorded


def _reference_frame(env: ImitationEnv, frame: int) -> Episode:
    """A one-frame episode that sits on the reference at ``frame`` (what a reset there gives)."""
    vec = env.vec
    vec.t[0] = frame
    q, x = vec.reference_qpos()[None], vec.reference_positions()[None]
    f, _ = vec.ref.index(vec.t[:1], vec.clip[:1])
    return Episode(x, x, q, q, 0.0, 0.0, 0.0, False, False, 1, vec.ref.qvel[f[0]].copy())


def follow_motion(policy: GaussianMLPPolicy, env_cfg: ImitationConfig, motion: Motion, residual: bool = True,
                  angle_residuals: bool = True, initial_state: tuple[np.ndarray, np.ndarray] | None = None,
                  stop_when: StopRule | None = None, stop_at_fall: bool = False) -> FollowedMotion:
    """Track ``motion`` (on ``env_cfg.humanoid``'s skeleton) from its first to its last frame, resetting to
    the reference at every fall.

    ``residual=False`` zeroes the residual forces (the unaided humanoid); ``angle_residuals=False`` zeroes the
    residual target angles (PD straight to the reference). ``initial_state`` (qpos, qvel) starts the humanoid
    there instead of on the reference's first frame (to chain motions: pass the previous result's
    ``sim_qpos[-1]`` and ``final_qvel``). ``stop_when(observation, policy)`` returning True counts as a
    fall: the humanoid is reset onto the reference there (a fail-safe). ``stop_at_fall`` ends the result at
    the first fall instead: it holds the simulated frames before it and ``resets == [num_frames]``, the frame a
    reset would have put the humanoid back at (for a caller that recovers its own way)."""
    if motion.num_frames < 2:
        raise ValueError(f"{motion.name}: a motion to follow needs at least 2 frames, got {motion.num_frames}")
    if abs(motion.fps - env_cfg.policy_hz) > 1e-6:
        motion = motion.resample(env_cfg.policy_hz)
    # followed once to its last frame: a cyclic clip would loop on past it (and be cut every episode_steps)
    motion = dataclasses.replace(motion, cyclic=False)
    env = ImitationEnv(env_cfg, motions=[motion])
    try:
        parts: list[tuple[Episode, int]] = []
        resets: list[int] = []
        start, last = 0, motion.num_frames - 1
        while start < last:
            episode = run_episode(policy, env, clip=0, start_frame=start, residual=residual,
                                  angle_residuals=angle_residuals, stop_when=stop_when,
                                  initial_state=initial_state if start == 0 else None)
            kept = _kept_frames(episode)
            parts.append((episode, kept))
            start += kept
            if start <= last:
                resets.append(start)
                if stop_at_fall:
                    break
        if start == last and not (stop_at_fall and resets):  # it fell on the last step: the reset state there
            parts.append((_reference_frame(env, last), 1))
    finally:
        env.close()
    steps = np.array([max(len(e.sim_qpos) - 1, 0) for e, _ in parts], dtype=float)
    force = float(np.average([e.residual_force for e, _ in parts], weights=steps)) if steps.sum() else 0.0
    return FollowedMotion(
        sim_qpos=np.concatenate([e.sim_qpos[:k] for e, k in parts]),
        sim_positions=np.concatenate([e.sim_positions[:k] for e, k in parts]),
        ref_positions=np.concatenate([e.ref_positions[:k] for e, k in parts]),
        ref_qpos=np.concatenate([e.ref_qpos[:k] for e, k in parts]),
        resets=resets, residual_force_n=force, final_qvel=parts[-1][0].final_qvel)
