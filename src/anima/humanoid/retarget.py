"""Motion -> joint coordinates of a humanoid, and retargeting between skeletons of one topology."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from anima.motion.motion import Motion
from anima.motion.skeleton import Skeleton


def motion_to_qpos(motion: Motion) -> np.ndarray:
    """qpos [T, 7 + D] of the humanoid built from ``motion.skeleton``: root position, root quaternion
    (wxyz), then hinge angles in skeleton DoF order."""
    return np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)


def qpos_to_qvel(model: mujoco.MjModel, qpos: np.ndarray, fps: float) -> np.ndarray:
    """qvel [T, nv] by finite differences with MuJoCo's own manifold difference (so the free joint's
    linear velocity is in world and its angular velocity in the root's local frame, as in qvel).

    Central differences inside the clip, one-sided at the ends.
    """
    t = len(qpos)
    qvel = np.zeros((t, model.nv))
    if t < 2:
        return qvel
    dt = 1.0 / fps
    fwd = np.zeros((t - 1, model.nv))
    for i in range(t - 1):
        mujoco.mj_differentiatePos(model, fwd[i], dt, qpos[i], qpos[i + 1])
    qvel[0], qvel[-1] = fwd[0], fwd[-1]
    qvel[1:-1] = 0.5 * (fwd[:-1] + fwd[1:])
    return qvel


def retarget(motion: Motion, target: Skeleton, scale_root: bool = True) -> Motion:
    """Play ``motion`` on ``target``: copy each hinge angle by DoF name (``<joint>_<axis>``; DoFs the
    source lacks stay 0), keep the root orientation, and scale the root path by the ratio of leg lengths
    (so a shorter skeleton takes shorter steps and stands lower)."""
    src_index = {n: i for i, n in enumerate(motion.skeleton.dof_names)}
    angles = np.zeros((motion.num_frames, target.num_dofs))
    for k, name in enumerate(target.dof_names):
        if name in src_index:
            angles[:, k] = motion.angles[:, src_index[name]]
    ratio = 1.0
    if scale_root:
        src_leg = motion.skeleton.leg_length()
        ratio = target.leg_length() / src_leg if src_leg > 0 else 1.0
    return replace(motion, skeleton=target, angles=angles, root_pos=motion.root_pos * ratio)


def ground(motion: Motion, clearance: float = 0.0) -> Motion:
    """Shift the root height so the lowest joint over the whole clip sits ``clearance`` above z = 0."""
    lowest = motion.global_positions()[..., 2].min()
    shift = np.array([0.0, 0.0, clearance - lowest])
    return replace(motion, root_pos=motion.root_pos + shift)
