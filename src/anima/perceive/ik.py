"""Inverse kinematics: HumanEva-15 world joints ``[T, 15, 3]`` -> a ``cmu08`` :class:`anima.motion.Motion`.

The universal tracker is trained on the unscaled ``cmu08`` humanoid, so the humanoid is kept as it is and
the estimate is brought to it.

**Joint map**: :func:`anima.perceive.virtual.anchors_of` (the one of the CMU virtual views): limbs at bone
starts, the head at the end of the ``head`` bone, the pelvis and the thorax where HumanEva has them.

**Bone lengths**: the input's bone *directions* are kept and its lengths replaced by ``cmu08``'s
(:func:`set_bone_lengths`): walking the HumanEva tree from the pelvis, each child is placed at its parent plus
the ``cmu08`` length of that bone (measured at the rest pose) along the input's bone direction. The pelvis
stays where the input has it, so the root is placed from the pelvis (horizontally exactly; its height is
then set by the floor rule of :func:`ground_motion`).

**Solver** (:meth:`HumanEvaIK.solve`): damped least squares (Levenberg-Marquardt) on all frames at once, per frame
over the root position, a root rotation increment (world frame) and the 32 hinge angles, minimizing
``sum_j w_j ||x_j(q) - target_j||^2 + mu ||angles||^2`` (``mu`` keeps the hinges no point sees, the wrist
twist and the ankles, at zero) with analytic Jacobians (a hinge of axis ``a`` at ``c`` moves a point ``x``
by ``a x (x - c)``), the angles clipped to the humanoid's joint limits after every step. Start: the root
rotation from the pelvis-thorax and hip-hip axes, the hinges at zero.

**Floor** (:func:`ground_motion`): the tracker's environment shifts every reference so that its lowest
joint over the whole clip touches the floor (``anima.humanoid.ground``), which one bad frame of a noisy
estimate would spoil. So the motion's height is shifted by a constant that puts the 5th percentile of the
per-frame lowest joint at ``z = 0``, and each frame still below the floor is lifted onto it: the
environment's own shift is then 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from anima.motion import Motion
from anima.motion.rotations import matrix_to_quat, quat_to_matrix, rotvec_to_quat
from anima.motion.skeleton import Skeleton
from anima.perceive.humaneva import JOINTS, NUM_JOINTS, PARENTS
from anima.perceive.virtual import CMU_JOINT_MAP, anchors_of

HUMANOID = "cmu08"
FLOOR_PERCENTILE = 5.0
AXIS = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


@dataclasses.dataclass
class Kinematics:
    """Forward kinematics of a skeleton with per-frame world transforms ``[T, J, 3]`` and ``[T, J, 3, 3]``."""

    skeleton: Skeleton

    def __post_init__(self) -> None:
        s = self.skeleton
        self.rest = quat_to_matrix(s.rest_quats)  # [J, 3, 3]
        self.ancestors = [self._ancestors(i) for i in range(s.num_joints)]

    def _ancestors(self, i: int) -> set[int]:
        out = set()
        while i >= 0:
            out.add(i)
            i = self.skeleton.joints[i].parent
        return out

    def forward(self, root_pos: np.ndarray, root_rot: np.ndarray, angles: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, list[list[tuple[np.ndarray, np.ndarray]]]]:
        """Joint positions ``[T, J, 3]``, frames ``[T, J, 3, 3]`` and each joint's hinges as (world axis
        ``[T, 3]``, pivot ``[T, 3]``) pairs."""
        s = self.skeleton
        t = len(root_pos)
        pos = np.zeros((t, s.num_joints, 3))
        rot = np.zeros((t, s.num_joints, 3, 3))
        hinges: list[list[tuple[np.ndarray, np.ndarray]]] = []
        for i, (joint, sl) in enumerate(zip(s.joints, s.dof_slices, strict=True)):
            if joint.parent < 0:
                pos[:, i], rot[:, i] = root_pos, root_rot @ self.rest[i]
                hinges.append([])
                continue
            p = joint.parent
            pos[:, i] = pos[:, p] + rot[:, p] @ joint.offset
            frame = rot[:, p] @ self.rest[i]
            own = []
            for axis, theta in zip(joint.dof_axes, angles[:, sl].T, strict=True):
                own.append((frame @ AXIS[axis], pos[:, i]))
                frame = frame @ _axis_rotation(axis, theta)
            rot[:, i] = frame
            hinges.append(own)
        return pos, rot, hinges


def _axis_rotation(axis: str, theta: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[T, 3, 3]`` about a coordinate axis."""
    c, s = np.cos(theta), np.sin(theta)
    one, zero = np.ones_like(theta), np.zeros_like(theta)
    rows = {"x": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
            "y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
            "z": [[c, -s, zero], [s, c, zero], [zero, zero, one]]}[axis]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.moveaxis(np.array([[zero, -z, y], [z, zero, -x], [-y, x, zero]]), (0, 1), (-2, -1))


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Settings of :meth:`HumanEvaIK.solve` (module docstring)."""

    iterations: int = 40
    damping: float = 1e-2  # Levenberg-Marquardt lambda (m^2)
    angle_prior: float = 1e-5  # mu: m^2 per rad^2 of hinge angle
    head_weight: float = 0.5  # the head point is the least reliable in both skeletons


class HumanEvaIK:
    """Damped least squares IK of HumanEva-15 joints onto a skeleton (module docstring)."""

    def __init__(self, skeleton: Skeleton, joint_map: dict[str, str] = CMU_JOINT_MAP, cfg: IKConfig = IKConfig()):
        self.skeleton, self.cfg = skeleton, cfg
        self.kin = Kinematics(skeleton)
        self.anchors = [(skeleton.index(a.joint), a.offset) for a in anchors_of(skeleton, joint_map)]
        self.weights = np.ones(NUM_JOINTS)
        self.weights[JOINTS.index("head")] = cfg.head_weight
        self.limits = skeleton.dof_limits
        rest = self.rest_points()
        self.bone_lengths = np.array([np.linalg.norm(rest[j] - rest[p]) if p >= 0 else 0.0
                                      for j, p in enumerate(PARENTS)])

    def rest_points(self) -> np.ndarray:
        """The 15 points ``[15, 3]`` at the rest pose with the root at the origin (root frame)."""
        one = np.zeros((1, 3)), np.eye(3)[None], np.zeros((1, self.skeleton.num_dofs))
        return self.points_at(*one)[0]

    def points_at(self, root_pos: np.ndarray, root_rot: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """The 15 HumanEva points ``[T, 15, 3]`` of the skeleton posed by (root, rotation matrix, angles)."""
        pos, rot, _ = self.kin.forward(root_pos, root_rot, angles)
        return self._points(pos, rot)

    def _points(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        return np.stack([pos[:, j] + rot[:, j] @ offset for j, offset in self.anchors], axis=1)

    def _jacobian(self, pos: np.ndarray, rot: np.ndarray, hinges, root: np.ndarray) -> np.ndarray:
        """``[T, 45, 6 + D]``: d(points) / d(root position, root rotation increment, hinge angles)."""
        t, d = len(pos), self.skeleton.num_dofs
        jac = np.zeros((t, NUM_JOINTS, 3, 6 + d))
        jac[:, :, :, :3] = np.eye(3)
        for k, (j, offset) in enumerate(self.anchors):
            x = pos[:, j] + rot[:, j] @ offset
            jac[:, k, :, 3:6] = -_skew(x - root)
            for g in self.kin.ancestors[j]:
                first = 6 + self.skeleton.dof_slices[g].start
                for h, (axis, pivot) in enumerate(hinges[g], first):
                    jac[:, k, :, h] = np.cross(axis, x - pivot)
        return jac.reshape(t, 3 * NUM_JOINTS, 6 + d)

    def initial_root(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Root position ``[T, 3]`` and rotation ``[T, 3, 3]`` that align the rest pose's pelvis, its
        pelvis-thorax axis and its hip-hip axis with the targets'."""
        rest = self.rest_points()
        up_r, left_r = _frame_axes(rest[None])
        up, left = _frame_axes(targets)
        rest_frame = _orthonormal(up_r, left_r)[0]
        rot = _orthonormal(up, left) @ rest_frame.T
        pelvis = JOINTS.index("pelvis")
        return targets[:, pelvis] - rot @ rest[pelvis], rot

    def solve(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(root position ``[T, 3]``, root rotation ``[T, 3, 3]``, angles ``[T, D]``) whose points fit the
        input ``joints [T, 15, 3]`` with this skeleton's rest bone lengths (:func:`set_bone_lengths`), in
        weighted least squares. The trunk (pelvis -> thorax) and the neck (thorax -> head) run through
        bending joints, so their lengths change a little with the bend (1 cm at 0.2 rad of ``upperback``):
        a pose of this skeleton is recovered exactly when its spine and neck are straight, and to about that
        much otherwise."""
        cfg, d, t = self.cfg, self.skeleton.num_dofs, len(joints)
        root_pos, root_rot = self.initial_root(joints)
        angles = np.zeros((t, d))
        w = np.repeat(self.weights, 3)
        prior = np.concatenate([np.zeros(6), np.full(d, cfg.angle_prior)])
        targets = set_bone_lengths(joints, self.bone_lengths)
        for _ in range(cfg.iterations):
            pos, rot, hinges = self.kin.forward(root_pos, root_rot, angles)
            err = (targets - self._points(pos, rot)).reshape(t, -1)
            jac = self._jacobian(pos, rot, hinges, root_pos)
            jtw = jac.transpose(0, 2, 1) * w
            lhs = jtw @ jac + np.diag(prior + cfg.damping)
            rhs = (jtw @ err[..., None])[..., 0] - prior * np.concatenate([np.zeros((t, 6)), angles], axis=1)
            step = np.linalg.solve(lhs, rhs[..., None])[..., 0]
            root_pos = root_pos + step[:, :3]
            root_rot = quat_to_matrix(rotvec_to_quat(step[:, 3:6])) @ root_rot
            angles = np.clip(angles + step[:, 6:], self.limits[:, 0], self.limits[:, 1])
        return root_pos, root_rot, angles


def _frame_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pelvis -> thorax, right hip -> left hip) of HumanEva points ``[T, 15, 3]``."""
    up = points[:, JOINTS.index("thorax")] - points[:, JOINTS.index("pelvis")]
    left = points[:, JOINTS.index("lhip")] - points[:, JOINTS.index("rhip")]
    return up, left


def _orthonormal(up: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[T, 3, 3]`` with columns (left, up, left x up), Gram-Schmidt from ``up``."""
    u = up / np.linalg.norm(up, axis=-1, keepdims=True)
    left = left - (left * u).sum(-1, keepdims=True) * u
    lft = left / np.linalg.norm(left, axis=-1, keepdims=True)
    return np.stack([lft, u, np.cross(lft, u)], axis=-1)


def set_bone_lengths(joints: np.ndarray, bone_lengths: np.ndarray) -> np.ndarray:
    """``joints [T, 15, 3]`` with every bone's length set to ``bone_lengths [15]`` (indexed by the child
    joint) along its own direction, from the pelvis outward (module docstring)."""
    out = joints.copy()
    for j, p in enumerate(PARENTS):  # parents come before children
        if p < 0:
            continue
        bone = joints[:, j] - joints[:, p]
        unit = bone / np.maximum(np.linalg.norm(bone, axis=-1, keepdims=True), 1e-9)
        out[:, j] = out[:, p] + bone_lengths[j] * unit
    return out


def ground_motion(motion: Motion) -> Motion:
    """The floor rule of the module docstring: a constant height shift, then frames below the floor lifted."""
    lowest = motion.global_positions()[..., 2].min(axis=1)
    shift = -np.percentile(lowest, FLOOR_PERCENTILE)
    lift = np.maximum(0.0, -(lowest + shift))
    root = motion.root_pos.copy()
    root[:, 2] += shift + lift
    return dataclasses.replace(motion, root_pos=root)


def joints_to_motion(joints: np.ndarray, fps: float, ik: HumanEvaIK | None = None, name: str = "estimate") -> Motion:
    """A grounded ``cmu08`` motion at ``fps`` whose HumanEva points follow ``joints [T, 15, 3]`` (world, m)."""
    from anima.humanoid import load_preset

    ik = ik or HumanEvaIK(load_preset(HUMANOID))
    return pose_to_motion(ik.skeleton, fps, *ik.solve(np.asarray(joints, np.float64)), name=name)


def pose_to_motion(skeleton: Skeleton, fps: float, root_pos: np.ndarray, root_rot: np.ndarray, angles: np.ndarray,
                   name: str = "estimate") -> Motion:
    """The grounded (:func:`ground_motion`) motion of per-frame poses: root positions ``[T, 3]``, root
    rotation matrices ``[T, 3, 3]`` and hinge angles ``[T, D]``."""
    return ground_motion(Motion(skeleton, fps, root_pos, matrix_to_quat(root_rot), angles, name=name))

