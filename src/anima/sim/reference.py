"""A reference clip prepared for tracking: everything the imitation reward and observations need, per
policy-rate frame, precomputed once with MuJoCo's own kinematics on the simulated humanoid's model.

Cyclic clips loop: frame ``t`` past the end maps to ``t mod (T - 1)`` with the root's horizontal
displacement of each completed cycle carried over (the heading is assumed to return to its start).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from anima.humanoid import ground, motion_to_qpos, qpos_to_qvel
from anima.motion.motion import Motion
from anima.sim import frames


@dataclass
class Reference:
    qpos: np.ndarray  # [T, nq]
    qvel: np.ndarray  # [T, nv]
    body_pos: np.ndarray  # [T, J, 3] world positions of the skeleton's joints
    local_quat: np.ndarray  # [T, J-1, 4] each non-root body relative to its parent
    ee_local: np.ndarray  # [T, E, 3] end effectors relative to the root, heading frame
    heading: np.ndarray  # [T] root yaw
    root_lin_vel: np.ndarray  # [T, 3] root linear velocity in the heading frame
    root_tilt: np.ndarray  # [T, 4] root orientation without heading
    bone_low: np.ndarray  # [T, J] height of each bone's lower end (its joint or a child joint), m
    fps: float
    cyclic: bool
    min_root_height: float

    @property
    def num_frames(self) -> int:
        return len(self.qpos)

    def index(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frame indices into the arrays for episode times ``t`` [N], and root offsets [N, 3] to add to
        world positions (non-zero only for cyclic clips past their first cycle)."""
        t = np.asarray(t)
        if not self.cyclic:
            return np.minimum(t, self.num_frames - 1), np.zeros((*t.shape, 3))
        period = self.num_frames - 1
        cycles, f = np.divmod(t, period)
        shift = self.qpos[period, :3] - self.qpos[0, :3]
        shift[2] = 0.0
        return f, cycles[..., None] * shift


def build_reference(motion: Motion, model: mujoco.MjModel, body_ids: np.ndarray, parent_index: np.ndarray,
                    ee_index: np.ndarray, fps: float, clearance: float = 0.0) -> Reference:
    """Resample ``motion`` (already on the humanoid's skeleton) to ``fps`` and run kinematics per frame."""
    motion = ground(motion.resample(fps), clearance)
    qpos = motion_to_qpos(motion)
    qvel = qpos_to_qvel(model, qpos, fps)
    data = mujoco.MjData(model)
    t = len(qpos)
    body_pos = np.empty((t, len(body_ids), 3))
    body_quat = np.empty((t, len(body_ids), 4))
    for i in range(t):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        body_pos[i] = data.xpos[body_ids]
        body_quat[i] = data.xquat[body_ids]
    local = frames.local_quats(body_quat, parent_index)
    heading = frames.yaw(qpos[:, 3:7])
    bone_low = body_pos[..., 2].copy()
    for child, parent in enumerate(parent_index):
        if parent >= 0:
            bone_low[:, parent] = np.minimum(bone_low[:, parent], body_pos[:, child, 2])
    ee = frames.to_heading(body_pos[:, ee_index] - body_pos[:, :1], heading[:, None])
    lin_vel = frames.to_heading(qvel[:, :3], heading)
    return Reference(qpos, qvel, body_pos, local, ee, heading, lin_vel, frames.dehead(qpos[:, 3:7]), bone_low, fps,
                     motion.cyclic, float(qpos[:, 2].min()))
