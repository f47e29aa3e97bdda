"""Reference clips prepared for tracking: everything the imitation reward and observations need, per
policy-rate frame, precomputed once with MuJoCo's own kinematics on the simulated humanoid's model.

One :class:`Reference` holds a library of clips: every per-frame array is the concatenation of the clips'
frames, and clip ``c`` owns rows ``clip_start[c] : clip_start[c] + clip_frames[c]``. Each world tracks
its own (clip, frame); :meth:`Reference.index` turns them into rows. A single clip is the library of one
(clip 0 starting at row 0), which computes exactly what the single-clip reference did.

Cyclic clips loop: frame ``t`` past the end maps to ``t mod (T - 1)`` with the root's horizontal
displacement of each completed cycle carried over (the heading is assumed to return to its start).

A clip's rows are a slot of fixed size: :meth:`Reference.replace_clip` writes another motion of the same
frame count into them in place (generated segments, one slot per world), so every other clip keeps its
rows, the arrays keep their identity (views and device tensors stay valid) and the cost is one clip's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import mujoco
import numpy as np

from anima.humanoid import ground, motion_to_qpos, qpos_to_qvel
from anima.motion.motion import Motion
from anima.sim import frames


@dataclass(frozen=True, eq=False)
class ClipBuilder:
    """What turns a motion into one clip's arrays: the humanoid's model and skeleton indices (numpy, on the
    host), the policy rate and the ground clearance. Kept by the :class:`Reference` it built."""

    model: mujoco.MjModel
    body_ids: np.ndarray
    parent_index: np.ndarray
    ee_index: np.ndarray
    fps: float
    clearance: float = 0.0

    def arrays(self, motion: Motion) -> dict[str, np.ndarray]:
        return _clip_arrays(motion, self.model, self.body_ids, self.parent_index, self.ee_index, self.fps,
                            self.clearance)


@dataclass
class Reference:
    qpos: np.ndarray  # [F, nq]  (F: frames of all clips)
    qvel: np.ndarray  # [F, nv]
    body_pos: np.ndarray  # [F, J, 3] world positions of the skeleton's joints
    body_quat: np.ndarray  # [F, J, 4] world orientations of the bodies
    body_vel: np.ndarray  # [F, J, 3] world linear velocities of the joints (central differences), m/s
    local_quat: np.ndarray  # [F, J-1, 4] each non-root body relative to its parent
    ee_local: np.ndarray  # [F, E, 3] end effectors relative to the root, heading frame
    heading: np.ndarray  # [F] root yaw
    root_lin_vel: np.ndarray  # [F, 3] root linear velocity in the heading frame
    root_tilt: np.ndarray  # [F, 4] root orientation without heading
    bone_low: np.ndarray  # [F, J] height of each bone's lower end (its joint or a child joint), m
    fps: float
    clip_start: np.ndarray  # [C] first row of each clip
    clip_frames: np.ndarray  # [C] frames of each clip
    clip_cyclic: np.ndarray  # [C] bool
    clip_min_root: np.ndarray  # [C] lowest root height of each clip, m
    names: list[str]
    builder: ClipBuilder | None = None  # set by build_reference; needed by replace_clip

    @property
    def num_clips(self) -> int:
        return len(self.clip_start)

    @property
    def num_frames(self) -> int:
        """Frames of clip 0 (the clip, for a single-clip reference)."""
        return int(self.clip_frames[0])

    @property
    def cyclic(self) -> bool:
        """Whether every clip loops (the flag of the clip, for a single-clip reference)."""
        return bool(self.clip_cyclic.all())

    @cyclic.setter
    def cyclic(self, value: bool) -> None:
        self.clip_cyclic[:] = value

    def index(self, t: Any, clip: Any = 0) -> tuple[Any, Any]:
        """Rows into the arrays for episode times ``t`` of clips ``clip`` (broadcast together), and root
        offsets [..., 3] to add to world positions (non-zero only for cyclic clips past their first cycle).
        In the namespace of the arrays (numpy, or torch after :meth:`on`); on torch without a branch on the
        data: a non-cyclic clip's offset is 0 times its displacement, which adds to positions as exactly 0."""
        xp, where = frames.namespace(self.qpos), self.qpos.device
        t, clip = xp.asarray(t, device=where), xp.asarray(clip, device=where)
        if clip.shape != t.shape:  # the env's calls have them of one shape: broadcast_to costs as much as the rest
            clip = xp.broadcast_to(clip, t.shape)
        start, length, cyclic = (frames.lookup(table, clip) for table in (self.clip_start, self.clip_frames,
                                                                          self.clip_cyclic))
        if xp is np and not cyclic.any():  # numpy skips the offsets (a device path never branches on data)
            return start + np.minimum(t, length - 1), np.zeros((*t.shape, 3))
        period = xp.maximum(length - 1, 1)  # a one-frame clip's displacement below is 0
        cycles, f = t // period, t % period
        shift = self.qpos[start + length - 1, :3] - self.qpos[start, :3]
        shift[..., 2] = 0.0
        rows = xp.where(cyclic, start + f, start + xp.minimum(t, length - 1))
        return rows, xp.where(cyclic, cycles, 0)[..., None] * shift

    def on(self, like: Any) -> Reference:
        """This reference with every array in the namespace and on the device of ``like`` (the physics'
        torch tensors), floats in its dtype: moved once at construction, read every step."""
        arrays = {f.name: frames.moved(getattr(self, f.name), like) for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        return replace(self, **arrays)

    def replace_clip(self, slot: int, motion: Motion) -> None:
        """Clip ``slot`` becomes ``motion`` (on the humanoid's skeleton), in place: its rows are rebuilt with
        the code that built them and written into every per-frame array (numpy, or torch after :meth:`on`,
        in its device and dtype), with its cyclic flag, lowest root height and name. ``motion`` must have
        the slot's frame count at the reference's rate (a slot keeps its size: module docstring)."""
        if self.builder is None:
            raise ValueError("replace_clip: this reference was not made by build_reference (no builder)")
        if not 0 <= slot < self.num_clips:
            raise IndexError(f"replace_clip: slot {slot} out of range for {self.num_clips} clips")
        arrays = self.builder.arrays(motion)
        frames_new, size = len(arrays["qpos"]), int(self.clip_frames[slot])
        if frames_new != size:
            raise ValueError(f"replace_clip: slot {slot} holds {size} frames, {motion.name!r} has {frames_new} at "
                             f"{self.fps:g} Hz (a slot keeps its size so the other clips keep their rows)")
        start = int(self.clip_start[slot])
        for key, value in arrays.items():
            table = getattr(self, key)
            table[start : start + size] = frames.moved(value, table)
        self.clip_cyclic[slot] = bool(motion.cyclic)
        self.clip_min_root[slot] = float(arrays["qpos"][:, 2].min())
        self.names[slot] = motion.name

    def local_frame(self, rows: np.ndarray, clip: np.ndarray | int = 0) -> np.ndarray:
        """Frame numbers within their clips of ``rows``."""
        return rows - self.clip_start[clip]


def _clip_arrays(motion: Motion, model: mujoco.MjModel, body_ids: np.ndarray, parent_index: np.ndarray,
                 ee_index: np.ndarray, fps: float, clearance: float) -> dict[str, np.ndarray]:
    """The per-frame arrays of one clip (already on the humanoid's skeleton), resampled to ``fps``."""
    motion = ground(motion.resample(fps), clearance)
    qpos = motion_to_qpos(motion)
    qvel = qpos_to_qvel(model, qpos, fps)
    data = mujoco.MjData(model)
    t = len(qpos)
    body_pos = np.empty((t, len(body_ids), 3))
    body_quat = np.empty((t, len(body_ids), 4))
    for i in range(t):  # once per frame at load time, never in a step
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        body_pos[i] = data.xpos[body_ids]
        body_quat[i] = data.xquat[body_ids]
    heading = frames.yaw(qpos[:, 3:7])
    bone_low = body_pos[..., 2].copy()
    for child, parent in enumerate(parent_index):
        if parent >= 0:
            bone_low[:, parent] = np.minimum(bone_low[:, parent], body_pos[:, child, 2])
    body_vel = np.gradient(body_pos, axis=0) * fps if t > 1 else np.zeros_like(body_pos)
    return {
        "qpos": qpos, "qvel": qvel, "body_pos": body_pos, "body_quat": body_quat, "body_vel": body_vel,
        "local_quat": frames.local_quats(body_quat, parent_index),
        "ee_local": frames.to_heading(body_pos[:, ee_index] - body_pos[:, :1], heading[:, None]),
        "heading": heading, "root_lin_vel": frames.to_heading(qvel[:, :3], heading),
        "root_tilt": frames.dehead(qpos[:, 3:7]), "bone_low": bone_low,
    }


def build_reference(motions: Motion | Sequence[Motion], model: mujoco.MjModel, body_ids: np.ndarray,
                    parent_index: np.ndarray, ee_index: np.ndarray, fps: float, clearance: float = 0.0) -> Reference:
    """Resample each clip (already on the humanoid's skeleton) to ``fps``, run kinematics per frame and
    concatenate the clips into one :class:`Reference`."""
    motions = [motions] if isinstance(motions, Motion) else list(motions)
    if not motions:
        raise ValueError("build_reference: no clips")
    builder = ClipBuilder(model, np.asarray(body_ids), np.asarray(parent_index), np.asarray(ee_index), fps, clearance)
    clips = [builder.arrays(m) for m in motions]
    lengths = np.array([len(c["qpos"]) for c in clips], dtype=np.int64)
    arrays = {key: np.concatenate([c[key] for c in clips]) for key in clips[0]}
    return Reference(**arrays, fps=fps, clip_start=np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64),
                     clip_frames=lengths, clip_cyclic=np.array([m.cyclic for m in motions], dtype=bool),
                     clip_min_root=np.array([float(c["qpos"][:, 2].min()) for c in clips]),
                     names=[m.name for m in motions], builder=builder)
