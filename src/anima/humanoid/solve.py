"""Hinge angles that point a skeleton's bones along given world directions: batched least squares.

The unknowns per frame are the root orientation and every hinge angle of the target skeleton. Each
*segment* (a target joint to a mapped descendant joint, or to its own bone end) has a wanted world
direction (from the source clip); the solver minimises, over all frames at once,

    sum_segments || u_seg(q) - d_seg ||^2 + mu ||theta||^2,

with u the segment's unit direction under forward kinematics, by Levenberg-Marquardt with the analytic
Jacobian (a hinge about world axis a through point p moves a point x by a x (x - p)). ``mu`` is a small
pull towards the rest pose that settles what no segment sees (a twist about a bone with one child).
Hinges are kept in the skeleton's own axis order, so the result is exactly a set of angles the target's
MuJoCo joints can take.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anima.motion.rotations import (
    AXES,
    cross,
    matrix_to_quat,
    quat_from_axis_angle,
    quat_mul,
    quat_normalize,
    quat_rotate,
    rotvec_to_quat,
)
from anima.motion.skeleton import Skeleton

REST_PULL = 1e-3
ITERATIONS = 25  # Levenberg-Marquardt converges in ~20 on CMU, iClone, DeepMimic and AMP clips
END = -1  # a segment that ends at its start joint's bone end


@dataclass(frozen=True)
class Segment:
    start: int  # target joint index
    stop: int  # target joint index, or END (the start joint's bone end)
    direction: np.ndarray  # [T, 3] wanted unit world direction


def _skew(v: np.ndarray) -> np.ndarray:
    """[..., 3] -> [..., 3, 3] with skew(v) @ w = v x w."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


class _Kinematics:
    """Forward kinematics of a skeleton that also returns each hinge's world axis and pivot."""

    def __init__(self, skeleton: Skeleton):
        self.skel = skeleton
        self.hinge_joint = np.array([j for j, jt in enumerate(skeleton.joints) for _ in jt.dof_axes], dtype=int)
        # moves[h, j]: hinge h turns joint j's frame (j is the hinge's joint or below it)
        n = skeleton.num_joints
        below = np.eye(n, dtype=bool)
        for j in range(n - 1, 0, -1):
            below[skeleton.joints[j].parent] |= below[j]
        self.turns = below[self.hinge_joint]  # [H, J]

    def run(self, root_quat: np.ndarray, angles: np.ndarray):
        """Joint positions [T, J, 3] (root at the origin), frames [T, J, 4], hinge axes [T, H, 3]."""
        skel, t = self.skel, len(root_quat)
        pos = np.zeros((t, skel.num_joints, 3))
        rot = np.zeros((t, skel.num_joints, 4))
        axes = np.zeros((t, len(self.hinge_joint), 3))
        h = 0
        for j, joint in enumerate(skel.joints):
            if joint.parent < 0:
                rot[:, j] = root_quat
                continue
            p = joint.parent
            pos[:, j] = pos[:, p] + quat_rotate(rot[:, p], joint.offset)
            frame = quat_mul(rot[:, p], joint.rest_quat)
            for axis in joint.dof_axes:
                axes[:, h] = quat_rotate(frame, np.broadcast_to(AXES[axis], (t, 3)))
                frame = quat_mul(frame, quat_from_axis_angle(AXES[axis], angles[:, h]))
                h += 1
            rot[:, j] = frame
        return pos, rot, axes


class _Segments:
    """The segments as arrays: start/stop joints, which hinges move each end, wanted directions [T, S, 3]."""

    def __init__(self, kin: _Kinematics, segments: list[Segment]):
        skel = kin.skel
        self.start = np.array([s.start for s in segments], dtype=int)
        self.stop = np.array([s.stop for s in segments], dtype=int)
        self.to_end = self.stop == END
        self.bone_end = np.stack([skel.joints[s.start].bone_end for s in segments])
        carrier = np.where(self.to_end, self.start, [skel.joints[max(s.stop, 0)].parent for s in segments])
        # a joint's position moves with its ancestors' hinges, not its own; a bone end also with its own
        self.stop_moves = kin.turns[:, carrier].T  # [S, H]
        self.start_moves = (kin.turns[:, self.start] & (kin.hinge_joint[:, None] != self.start[None])).T
        self.direction = np.stack([s.direction for s in segments], axis=1)
        self.pair_segment, self.pair_hinge = np.nonzero(self.stop_moves | self.start_moves)
        self.pair_stop = self.stop_moves[self.pair_segment, self.pair_hinge].astype(float)
        self.pair_start = self.start_moves[self.pair_segment, self.pair_hinge].astype(float)

    def points(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        start = pos[:, self.start]
        at_end = start + quat_rotate(rot[:, self.start], self.bone_end)
        stop = np.where(self.to_end[None, :, None], at_end, pos[:, np.maximum(self.stop, 0)])
        return start, stop


def _residuals_and_jacobian(kin: _Kinematics, segs: _Segments, root_quat: np.ndarray, angles: np.ndarray):
    """Residuals [T, 3S] and their Jacobian [T, 3S, 3 + H] (root rotation first, then hinges)."""
    pos, rot, axes = kin.run(root_quat, angles)
    start, stop = segs.points(pos, rot)
    v = stop - start
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    u = v / length
    t, n_s = start.shape[:2]
    # only (segment, hinge) pairs where the hinge moves an end point: the Jacobian is mostly zeros
    pivot = pos[:, kin.hinge_joint[segs.pair_hinge]]  # [T, P, 3]
    axis = axes[:, segs.pair_hinge]
    d = (cross(axis, stop[:, segs.pair_segment] - pivot) * segs.pair_stop[None, :, None]
         - cross(axis, start[:, segs.pair_segment] - pivot) * segs.pair_start[None, :, None])
    dv = np.zeros((t, n_s, 3, 3 + kin.hinge_joint.size))
    dv[..., :3] = -_skew(v)
    dv[:, segs.pair_segment, :, 3 + segs.pair_hinge] = np.swapaxes(d, 0, 1)  # fancy indices come first
    project = (np.eye(3) - u[..., :, None] * u[..., None, :]) / length[..., None]
    jac = project @ dv
    res = u - segs.direction
    return res.reshape(t, -1), jac.reshape(t, 3 * n_s, -1)


def _cost(res: np.ndarray, angles: np.ndarray) -> np.ndarray:
    return (res**2).sum(-1) + REST_PULL * (angles**2).sum(-1)


def solve_directions(skeleton: Skeleton, segments: list[Segment], root_quat: np.ndarray,
                     iterations: int = ITERATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Root orientations [T, 4] and hinge angles [T, D] whose segment directions best match ``segments``,
    starting from ``root_quat`` and the rest pose."""
    kin = _Kinematics(skeleton)
    segs = _Segments(kin, segments)
    t, n_h = len(root_quat), skeleton.num_dofs
    angles = np.zeros((t, n_h))
    damping = np.full(t, 1e-2)
    res, jac = _residuals_and_jacobian(kin, segs, root_quat, angles)
    cost = _cost(res, angles)
    reg = np.concatenate([np.zeros(3), np.full(n_h, REST_PULL)])
    for _ in range(iterations):
        jac_t = np.swapaxes(jac, 1, 2)
        jtj = jac_t @ jac + np.eye(3 + n_h) * reg
        grad = (jac_t @ res[..., None])[..., 0] + np.concatenate([np.zeros((t, 3)), REST_PULL * angles], axis=1)
        step = -np.linalg.solve(jtj + damping[:, None, None] * np.eye(3 + n_h), grad[..., None])[..., 0]
        new_root = quat_normalize(quat_mul(rotvec_to_quat(step[:, :3]), root_quat))
        new_angles = angles + step[:, 3:]
        new_res, new_jac = _residuals_and_jacobian(kin, segs, new_root, new_angles)
        new_cost = _cost(new_res, new_angles)
        better = new_cost < cost
        root_quat = np.where(better[:, None], new_root, root_quat)
        angles = np.where(better[:, None], new_angles, angles)
        res = np.where(better[:, None], new_res, res)
        jac = np.where(better[:, None, None], new_jac, jac)
        cost = np.where(better, new_cost, cost)
        damping = np.where(better, damping / 3, damping * 4).clip(1e-6, 1e4)
    return root_quat, angles


def kabsch(local: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Rotations [T, 4] taking vectors ``local`` [K, 3] closest onto ``world`` [T, K, 3] (Wahba's problem)."""
    h = np.einsum("ki,tkj->tij", local, world)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", u, vt)))
    fix = np.ones((len(world), 3))
    fix[:, 2] = d
    return matrix_to_quat(np.einsum("tji,tj,tkj->tik", vt, fix, u))  # V diag(1, 1, d) U^T
