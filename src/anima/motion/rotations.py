"""Rotation utilities on numpy arrays. Quaternions are (w, x, y, z), MuJoCo's order, and broadcast.

scipy's ``Rotation`` uses (x, y, z, w); the two conversions below are the only place that order appears.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def to_scipy(quat: np.ndarray) -> Rotation:
    """(…, 4) wxyz -> scipy Rotation (flattened batch)."""
    q = np.asarray(quat, dtype=np.float64).reshape(-1, 4)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def from_scipy(rot: Rotation, shape: tuple[int, ...] = ()) -> np.ndarray:
    q = rot.as_quat().reshape(-1, 4)[:, [3, 0, 1, 2]]
    return q.reshape(*shape, 4)


def quat_identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b (apply b, then a)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (…, 3) by unit quaternions q (…, 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting (np.cross spends more time on axis handling than on math)."""
    a, b = np.broadcast_arrays(a, b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """axis (…, 3) unit, angle (…) radians -> (…, 4)."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    shape = q.shape[:-1]
    return to_scipy(q).as_matrix().reshape(*shape, 3, 3)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    shape = m.shape[:-2]
    return from_scipy(Rotation.from_matrix(m.reshape(-1, 3, 3)), shape)


def quat_angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in [0, pi] of each quaternion."""
    w = np.clip(np.abs(q[..., 0]) / np.linalg.norm(q, axis=-1), 0.0, 1.0)
    return 2.0 * np.arccos(w)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    shape = q.shape[:-1]
    return to_scipy(q).as_rotvec().reshape(*shape, 3)


def rotvec_to_quat(v: np.ndarray) -> np.ndarray:
    shape = v.shape[:-1]
    return from_scipy(Rotation.from_rotvec(v.reshape(-1, 3)), shape)


def quat_positive(q: np.ndarray) -> np.ndarray:
    """Pick the sign with w >= 0 (same rotation)."""
    return np.where(q[..., :1] < 0, -q, q)


def quat_continuous(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions lie in the same hemisphere."""
    q = np.moveaxis(np.array(q, dtype=np.float64), axis, 0)
    for t in range(1, len(q)):
        flip = np.sum(q[t] * q[t - 1], axis=-1) < 0
        q[t][flip] *= -1
    return np.moveaxis(q, 0, axis)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions, elementwise; t (…) in [0, 1]."""
    t = np.asarray(t)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin))
    w1 = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin))
    return quat_normalize(w0 * q0 + w1 * q1)


def euler_to_quat(angles: np.ndarray, axes: str) -> np.ndarray:
    """Intrinsic rotations about ``axes`` (e.g. "zyx"), first axis outermost: R = R_a0 R_a1 R_a2.

    This is MuJoCo's composition for consecutive hinges in one body and BVH's channel order.
    angles (…, len(axes)) radians.
    """
    angles = np.asarray(angles, dtype=np.float64)
    q = quat_identity(angles.shape[:-1])
    for i, name in enumerate(axes):
        q = quat_mul(q, quat_from_axis_angle(AXES[name], angles[..., i]))
    return q


def quat_to_euler(q: np.ndarray, axes: str) -> np.ndarray:
    """Inverse of :func:`euler_to_quat` for three distinct axes (the exact decomposition)."""
    shape = q.shape[:-1]
    if len(axes) != 3 or len(set(axes)) != 3:
        raise ValueError(f"quat_to_euler needs three distinct axes, got {axes!r}")
    with warnings.catch_warnings():  # gimbal lock is expected at times; scipy's answer is still exact
        warnings.simplefilter("ignore", UserWarning)
        angles = to_scipy(q).as_euler(axes.upper(), degrees=False)  # uppercase = intrinsic in scipy
    return angles.reshape(*shape, 3)


def project_to_axes(q: np.ndarray, axes: str) -> np.ndarray:
    """Angles about 1 or 2 hinge axes (intrinsic order) best matching rotation q.

    One axis: the swing-twist twist angle about it. Two axes: decompose with a third, orthogonal
    axis appended and drop that angle (exact when the rotation has no component about it).
    """
    if len(axes) == 1:
        axis = AXES[axes]
        w = q[..., 0]
        proj = q[..., 1:] @ axis
        return (2.0 * np.arctan2(proj, w))[..., None]
    missing = next(a for a in "xyz" if a not in axes)
    return quat_to_euler(q, axes + missing)[..., :2]


def heading_angle(q: np.ndarray) -> np.ndarray:
    """Yaw about +Z of the rotated +X axis (Z-up world), radians."""
    fwd = quat_rotate(q, np.broadcast_to(AXES["x"], (*q.shape[:-1], 3)))
    return np.arctan2(fwd[..., 1], fwd[..., 0])


def heading_quat(q: np.ndarray) -> np.ndarray:
    """The yaw-only part of q (rotation about +Z by :func:`heading_angle`)."""
    return quat_from_axis_angle(AXES["z"], heading_angle(q))


def angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """Finite-difference angular velocity [T, …, 3] (rad/s) in the *local* frame of q[t].

    Uses q_t^-1 q_{t+1} (forward difference); the last frame repeats the previous value.
    """
    dq = quat_mul(quat_conj(q[:-1]), q[1:])
    w = quat_to_rotvec(quat_positive(dq)) / dt
    return np.concatenate([w, w[-1:]], axis=0)
