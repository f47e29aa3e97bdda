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
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (rad, in [-pi, pi]): the twist of ``q`` about world +Z."""
    w, z = q[..., 0], q[..., 3]
    sign = np.where(w < 0, -1.0, 1.0)  # q and -q are one rotation; w >= 0 keeps the angle in [-pi, pi]
    return 2.0 * np.arctan2(sign * z, sign * w)


def rotate_z(v: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotate vectors [..., 3] about +Z by ``angle`` (rad), which broadcasts against ``v[..., 0]``."""
    c, s = np.cos(angle), np.sin(angle)
    x, y = v[..., 0], v[..., 1]
    return np.stack([c * x - s * y, s * x + c * y, v[..., 2]], axis=-1)


def to_heading(v: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """World vectors into the heading frame of yaw ``heading``."""
    return rotate_z(v, -heading)


def dehead(q: np.ndarray) -> np.ndarray:
    """q with its heading removed (the swing, whose z component is 0), sign fixed so w >= 0."""
    half = -0.5 * yaw(q)
    hw, hz = np.cos(half), np.sin(half)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.stack([hw * w - hz * z, hw * x - hz * y, hw * y + hz * x, hw * z + hz * w], axis=-1)
    return out * np.where(out[..., :1] < 0, -1.0, 1.0)


def local_quats(body_quat: np.ndarray, parent_index: np.ndarray) -> np.ndarray:
    """Each non-root body's orientation relative to its parent, [..., J-1, 4]."""
    return mul(conj(body_quat[..., parent_index[1:], :]), body_quat[..., 1:, :])


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of a^-1 b, elementwise over leading dims."""
    dot = np.abs(np.sum(a * b, axis=-1))
    return 2.0 * np.arccos(np.minimum(dot, 1.0))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors [..., 3] by unit quaternions [..., 4] (v' = q v q^-1)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
