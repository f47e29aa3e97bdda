"""The ``Motion`` type: a skeleton plus per-frame root pose and hinge angles, at a frame rate.

World frame is Z up, meters. Readers convert from their file's conventions (Y up, centimeters, inches)
so that every ``Motion`` looks the same to the rest of anima.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from anima.motion.rotations import (
    euler_to_quat,
    project_to_axes,
    quat_continuous,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_euler,
    slerp,
)
from anima.motion.skeleton import Skeleton

DEFAULT_FPS = 30.0


@dataclass(frozen=True)
class SourceInfo:
    """What a reader learned about its file beyond the motion itself; ``anima info`` prints it.

    ``unit``: the file's length unit (see :mod:`anima.motion.units`), ``unit_inferred`` when it was guessed
    from the skeleton's height rather than given; ``height_m``: the standing height in meters;
    ``notes``: anything the reader changed on the way in (e.g. translation channels folded into offsets).
    """

    format: str
    unit: str = "m"
    unit_inferred: bool = False
    height_m: float = float("nan")
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Motion:
    """A clip. Shapes: ``root_pos`` [T, 3] m, ``root_quat`` [T, 4] wxyz (world), ``angles`` [T, D] rad.

    ``angles`` follows ``skeleton.dof_names`` order. ``cyclic`` marks clips meant to loop.
    """

    skeleton: Skeleton
    fps: float
    root_pos: np.ndarray
    root_quat: np.ndarray
    angles: np.ndarray
    name: str = "motion"
    cyclic: bool = False
    source: SourceInfo | None = None

    def __post_init__(self) -> None:
        t = len(self.root_pos)
        if self.root_pos.shape != (t, 3) or self.root_quat.shape != (t, 4):
            raise ValueError(f"root shapes {self.root_pos.shape}, {self.root_quat.shape} do not match")
        if self.angles.shape != (t, self.skeleton.num_dofs):
            raise ValueError(f"angles {self.angles.shape} != ({t}, {self.skeleton.num_dofs}) DoFs")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")

    # ----------------------------------------------------------------------------- basic facts
    @property
    def num_frames(self) -> int:
        return len(self.root_pos)

    @property
    def duration(self) -> float:
        """Seconds spanned, (frames - 1) / fps."""
        return (self.num_frames - 1) / self.fps

    @property
    def joint_names(self) -> list[str]:
        return self.skeleton.names

    @property
    def parents(self) -> np.ndarray:
        return self.skeleton.parents

    # ----------------------------------------------------------------------------- kinematics
    def local_quats(self) -> np.ndarray:
        """Pose rotation of each joint's hinges, [T, J, 4] (identity for joints without DoFs)."""
        t, skel = self.num_frames, self.skeleton
        out = np.zeros((t, skel.num_joints, 4))
        out[..., 0] = 1.0
        for i, (joint, sl) in enumerate(zip(skel.joints, skel.dof_slices, strict=True)):
            if joint.dof_axes:
                out[:, i] = euler_to_quat(self.angles[:, sl], joint.dof_axes)
        return out

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: joint positions [T, J, 3] (m) and frame quaternions [T, J, 4] (world)."""
        skel = self.skeleton
        local = self.local_quats()
        pos = np.zeros((self.num_frames, skel.num_joints, 3))
        rot = np.zeros((self.num_frames, skel.num_joints, 4))
        for i, joint in enumerate(skel.joints):
            if joint.parent < 0:
                pos[:, i] = self.root_pos
                rot[:, i] = self.root_quat
                continue
            p = joint.parent
            pos[:, i] = pos[:, p] + quat_rotate(rot[:, p], joint.offset)
            rot[:, i] = quat_mul(quat_mul(rot[:, p], joint.rest_quat), local[:, i])
        return pos, rot

    def global_positions(self) -> np.ndarray:
        """Joint positions [T, J, 3], meters, Z up."""
        return self.global_transforms()[0]

    # ----------------------------------------------------------------------------- editing
    def slice(self, start: int, stop: int | None = None) -> Motion:
        sl = slice(start, stop)
        return replace(self, root_pos=self.root_pos[sl], root_quat=self.root_quat[sl], angles=self.angles[sl])

    def resample(self, fps: float = DEFAULT_FPS) -> Motion:
        """The clip at a new frame rate: linear root path, slerp for every rotation.

        Three-hinge joints are slerped as rotations and decomposed back into their axes (unwrapped
        over time); one- and two-hinge joints interpolate their angles linearly.
        """
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        n_new = int(np.floor(self.duration * fps + 1e-9)) + 1
        t_new = np.arange(n_new) / fps * self.fps  # in source frame units
        i0 = np.clip(np.floor(t_new).astype(int), 0, self.num_frames - 1)
        i1 = np.clip(i0 + 1, 0, self.num_frames - 1)
        w = t_new - i0
        root_pos = (1 - w)[:, None] * self.root_pos[i0] + w[:, None] * self.root_pos[i1]
        rq = quat_continuous(self.root_quat)
        root_quat = slerp(rq[i0], rq[i1], w)
        angles = (1 - w)[:, None] * self.angles[i0] + w[:, None] * self.angles[i1]
        local = self.local_quats()
        for j, (joint, sl) in enumerate(zip(self.skeleton.joints, self.skeleton.dof_slices, strict=True)):
            if len(joint.dof_axes) == 3:
                q = quat_continuous(local[:, j])
                eul = quat_to_euler(slerp(q[i0], q[i1], w), joint.dof_axes)
                angles[:, sl] = _match_branch(eul, angles[:, sl])
        return replace(self, fps=float(fps), root_pos=root_pos, root_quat=quat_normalize(root_quat),
                       angles=angles)

    def depth_first(self) -> Motion:
        """The same motion with joints in depth-first order, so ``angles`` line up with MuJoCo's qpos."""
        order = self.skeleton.depth_first_order()
        if order == list(range(self.skeleton.num_joints)):
            return self
        slices = self.skeleton.dof_slices
        cols = np.concatenate([np.arange(slices[i].start, slices[i].stop) for i in order]).astype(int)
        return replace(self, skeleton=self.skeleton.reordered(order), angles=self.angles[:, cols])

    def with_angles_from_quats(self, local: np.ndarray) -> Motion:
        """Replace hinge angles with the decomposition of local rotations [T, J, 4]."""
        angles = np.zeros_like(self.angles)
        for j, (joint, sl) in enumerate(zip(self.skeleton.joints, self.skeleton.dof_slices, strict=True)):
            if len(joint.dof_axes) == 3:
                angles[:, sl] = np.unwrap(quat_to_euler(local[:, j], joint.dof_axes), axis=0)
            elif joint.dof_axes:
                angles[:, sl] = np.unwrap(project_to_axes(local[:, j], joint.dof_axes), axis=0)
        return replace(self, angles=angles)


def _match_branch(euler: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Shift each decomposed angle by multiples of 2*pi to sit closest to a reference guess."""
    return euler + 2 * np.pi * np.round((reference - euler) / (2 * np.pi))
