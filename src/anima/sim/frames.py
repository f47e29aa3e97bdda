"""Small quaternion (wxyz) and heading-frame helpers, written for speed in the env's step.

The heading of a root orientation is the angle of its twist about world +Z (the swing-twist
decomposition q = twist_z * swing): 2 atan2(q_z, q_w). Unlike the yaw of one rotated body axis, it stays
put through a flip or a cartwheel (a rotation about any horizontal axis has no twist), and it is singular
only at exact inversions about a horizontal axis (q_w = q_z = 0). Features expressed in the heading frame
(world rotated by -heading) do not depend on where the humanoid faces, which is what makes an imitation
policy generalize over a clip. Every function broadcasts over leading dimensions.
"""

from __future__ import annotations

import numpy as np


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    first = aw * bw - ax * bx - ay * by - az * bz
    out = np.empty((*first.shape, 4), first.dtype)  # filled in place: np.stack costs more than the arithmetic
    out[..., 0] = first
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def components(v: np.ndarray) -> np.ndarray:
    """The components of vectors [..., C] laid out first and contiguous, [C, ...]: arithmetic on them
    runs over contiguous memory, which on the env's small arrays is faster than on strided views."""
    return np.ascontiguousarray(v.transpose(v.ndim - 1, *range(v.ndim - 1)))


def conj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``mul(conj(a), b)`` (a^-1 b for unit quaternions), bit for bit: every product a_i b_j in one array
    operation over the components laid out first, then the same sums in the same order, the signs of
    conj(a) folded in (x - (-y) is exactly x + y). Half the array operations of mul and conj."""
    p = components(a)[:, None] * components(b)[None, :]  # p[i, j] = a_i b_j
    first = p[0, 0] + p[1, 1] + p[2, 2] + p[3, 3]
    out = np.empty((*first.shape, 4), first.dtype)
    out[..., 0] = first
    out[..., 1] = p[0, 1] - p[1, 0] - p[2, 3] + p[3, 2]
    out[..., 2] = p[0, 2] + p[1, 3] - p[2, 0] - p[3, 1]
    out[..., 3] = p[0, 3] - p[1, 2] + p[2, 1] - p[3, 0]
    return out


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (rad, in [-pi, pi]): the twist of ``q`` about world +Z."""
    w, z = q[..., 0], q[..., 3]
    sign = np.where(w < 0, -1.0, 1.0)  # q and -q are one rotation; w >= 0 keeps the angle in [-pi, pi]
    return 2.0 * np.arctan2(sign * z, sign * w)


def turn(v: np.ndarray, cos: np.ndarray | float, sin: np.ndarray | float) -> np.ndarray:
    """Rotate vectors [..., 3] about +Z by the angle of cosine ``cos`` and sine ``sin`` (which broadcast
    against ``v[..., 0]``): the env computes them once per step for every vector it turns."""
    x, y = v[..., 0], v[..., 1]
    first = cos * x - sin * y
    out = np.empty((*first.shape, 3), first.dtype)
    out[..., 0] = first
    out[..., 1] = sin * x + cos * y
    out[..., 2] = v[..., 2]
    return out


def rotate_z(v: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotate vectors [..., 3] about +Z by ``angle`` (rad), which broadcasts against ``v[..., 0]``."""
    return turn(v, np.cos(angle), np.sin(angle))


def to_heading(v: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """World vectors into the heading frame of yaw ``heading``."""
    return rotate_z(v, -heading)


def dehead(q: np.ndarray, heading: np.ndarray | None = None) -> np.ndarray:
    """q with its heading removed (the swing, whose z component is 0), sign fixed so w >= 0; ``heading``:
    ``yaw(q)`` when the caller has it already."""
    half = -0.5 * (yaw(q) if heading is None else heading)
    hw, hz = np.cos(half), np.sin(half)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    first = hw * w - hz * z
    out = np.empty((*first.shape, 4), first.dtype)
    out[..., 0] = first
    out[..., 1] = hw * x - hz * y
    out[..., 2] = hw * y + hz * x
    out[..., 3] = hw * z + hz * w
    return out * np.where(out[..., :1] < 0, -1.0, 1.0)


def local_quats(body_quat: np.ndarray, parent_index: np.ndarray) -> np.ndarray:
    """Each non-root body's orientation relative to its parent, [..., J-1, 4]."""
    return conj_mul(body_quat[..., parent_index[1:], :], body_quat[..., 1:, :])


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of a^-1 b, elementwise over leading dims."""
    dot = np.abs(np.add.reduce(a * b, axis=-1))
    return 2.0 * np.arccos(np.minimum(dot, 1.0))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of vectors [..., 3], bit for bit (the same products and differences), without its
    axis handling, which costs more than the arithmetic on the env's small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    first = a1 * b2 - a2 * b1
    out = np.empty((*first.shape, 3), first.dtype)
    out[..., 0] = first
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors [..., 3] by unit quaternions [..., 4] (v' = q v q^-1)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)
