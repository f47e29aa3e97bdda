"""Small quaternion (wxyz) and heading-frame helpers, written for speed in the env's step.

The heading of a root orientation is the angle of its twist about world +Z (the swing-twist
decomposition q = twist_z * swing): 2 atan2(q_z, q_w). Unlike the yaw of one rotated body axis, it stays
put through a flip or a cartwheel (a rotation about any horizontal axis has no twist), and it is singular
only at exact inversions about a horizontal axis (q_w = q_z = 0). Features expressed in the heading frame
(world rotated by -heading) do not depend on where the humanoid faces, which is what makes an imitation
policy generalize over a clip. Every function broadcasts over leading dimensions.

Arrays: numpy arrays or torch tensors (the env's device path, :func:`namespace`), with one formula for
both. On numpy arrays every function calls the numpy functions it always called, so the env's numbers
stay bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from array_api_compat import array_namespace, is_torch_array

CONJ_SIGNS = (1.0, -1.0, -1.0, -1.0)
DEHEAD_SIGNS = (-1.0, -1.0, 1.0, 1.0)  # of q's components reversed (z, y, x, w) in dehead
_CONSTANTS: dict[tuple, Any] = {}  # constant() per (values, array kind, dtype, device): made once


def namespace(x: Any) -> ModuleType:
    """The array functions for ``x``: numpy itself for anything but a torch tensor (so the numpy path
    calls exactly the functions it called before the device path existed), the array-API namespace of
    torch for tensors (array-api-compat: ``xp.sum(x, axis=...)``, ``xp.concat``, ... on any device)."""
    if type(x) is np.ndarray:  # the numpy path, tested first: it runs ~60 times a step
        return np
    return array_namespace(x) if is_torch_array(x) else np


# The numpy path's fast forms of array-API functions that numpy implements as Python wrappers around one
# C call (np.sum, np.astype, np.stack, np.cumulative_sum): on the env's small arrays a wrapper costs as
# much as the arithmetic. Each computes what the wrapped call computes, bit for bit.
def total(x: Any, axis: int | tuple[int, ...]) -> Any:
    """``xp.sum(x, axis=axis)``. On numpy, a short last axis (the 3 or 4 components of vectors or
    quaternions, in arrays of many of them) is summed by whole-array additions: numpy's reduce runs one
    inner loop per vector there, several times slower; it adds a short axis from its first element on, so
    the same additions in the same order give the same bits."""
    if type(x) is np.ndarray:
        if axis == -1 and x.ndim > 2 and 1 < x.shape[-1] <= 4:
            out = x[..., 0] + x[..., 1]
            for i in range(2, x.shape[-1]):
                out += x[..., i]
            return out
        return np.add.reduce(x, axis=axis)
    return namespace(x).sum(x, axis=axis)


def gather(x: Any, index: Any, axis: int) -> Any:
    """``xp.take(x, index, axis=axis)`` (``x[..., index, ...]``); numpy's take is several times faster
    than its fancy indexing on the env's small arrays."""
    if type(x) is np.ndarray:
        return x.take(index, axis=axis)
    return namespace(x).take(x, index, axis=axis)


def lookup(table: Any, index: Any) -> Any:
    """``table[index]``: the rows of ``table`` at an integer array ``index`` of any shape (``take`` on numpy,
    several times faster than its fancy indexing on the env's small arrays)."""
    if type(table) is np.ndarray:
        return table.take(index, axis=0)
    return table[index]


def cast(x: Any, dtype: Any) -> Any:
    """``xp.astype(x, dtype)`` (a new array)."""
    if type(x) is np.ndarray:
        return x.astype(dtype)
    return namespace(x).astype(x, dtype)


def concat_as(parts: Sequence[Any], axis: int, dtype: Any) -> Any:
    """``xp.astype(xp.concat(parts, axis=axis), dtype)``; numpy casts while it copies, in one pass."""
    if type(parts[0]) is np.ndarray:
        return np.concatenate(parts, axis=axis, dtype=dtype)
    xp = namespace(parts[0])
    return xp.astype(xp.concat(parts, axis=axis), dtype)


def zero_rows(x: Any, rows: Any) -> Any:
    """``x`` [N, ...] with the rows where the mask ``rows`` [N] is set zeroed: ``xp.where`` on a device
    (no branch on its data); numpy writes into ``x`` itself, only when a row is set."""
    if type(x) is np.ndarray:
        if rows.any():
            x[rows] = 0.0
        return x
    return namespace(x).where(rows.reshape(-1, *(1,) * (x.ndim - 1)), 0.0, x)


def stack(parts: Sequence[Any]) -> Any:
    """``xp.stack(parts)`` of arrays of one shape."""
    if type(parts[0]) is np.ndarray:
        return np.array(parts)
    return namespace(parts[0]).stack(parts)


def cumulative_total(x: Any, axis: int) -> Any:
    """``xp.cumulative_sum(x, axis=axis)``."""
    if type(x) is np.ndarray:
        return np.add.accumulate(x, axis=axis)
    return namespace(x).cumulative_sum(x, axis=axis)


def last_axis(parts: Sequence[Any]) -> Any:
    """Arrays of one shape as the components of one array [..., len(parts)], filled in place (np.stack
    costs more than the arithmetic on the env's small arrays)."""
    first = parts[0]
    xp = namespace(first)
    out = xp.empty((*first.shape, len(parts)), dtype=first.dtype, device=first.device)
    for i, part in enumerate(parts):
        out[..., i] = part
    return out


def mul(a: Any, b: Any) -> Any:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return last_axis([aw * bw - ax * bx - ay * by - az * bz,
                      aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw])


def constant(values: tuple[float, ...], like: Any) -> Any:
    """``values`` as an array in the namespace, dtype and device of ``like``: made once per kind of array,
    so a step neither builds it again nor sends it to a device again."""
    key = (values, type(like), like.dtype, like.device)
    if key not in _CONSTANTS:
        _CONSTANTS[key] = namespace(like).asarray(values, dtype=like.dtype, device=like.device)
    return _CONSTANTS[key]


def reversed_components(v: Any) -> Any:
    """``v`` [..., C] with its components in reverse order (a view on numpy)."""
    return v[..., ::-1] if type(v) is np.ndarray else namespace(v).flip(v, axis=-1)


def conj(q: Any) -> Any:
    return q * constant(CONJ_SIGNS, q)


def components(v: Any) -> Any:
    """The components of vectors [..., C] laid out first and contiguous, [C, ...]: arithmetic on them
    runs over contiguous memory, which on the env's small arrays is faster than on strided views."""
    order = (v.ndim - 1, *range(v.ndim - 1))
    if type(v) is np.ndarray:
        return np.ascontiguousarray(v.transpose(order))
    xp = namespace(v)
    moved = xp.permute_dims(v, order)
    return xp.reshape(moved, moved.shape, copy=True)  # a copy in C order: contiguous


def conj_mul(a: Any, b: Any) -> Any:
    """``mul(conj(a), b)`` (a^-1 b for unit quaternions), bit for bit: every product a_i b_j in one array
    operation over the components laid out first, then the same sums in the same order, the signs of
    conj(a) folded in (x - (-y) is exactly x + y). Half the array operations of mul and conj."""
    p = components(a)[:, None] * components(b)[None, :]  # p[i, j] = a_i b_j
    return last_axis([p[0, 0] + p[1, 1] + p[2, 2] + p[3, 3],
                      p[0, 1] - p[1, 0] - p[2, 3] + p[3, 2],
                      p[0, 2] + p[1, 3] - p[2, 0] - p[3, 1],
                      p[0, 3] - p[1, 2] + p[2, 1] - p[3, 0]])


def positive_w(q: Any) -> Any:
    """Signs [..., 1] that make the w component of ``q`` non-negative (q and -q are one rotation)."""
    return namespace(q).where(q[..., :1] < 0, -1.0, 1.0)


def yaw(q: Any) -> Any:
    """Heading angle (rad, in [-pi, pi]): the twist of ``q`` about world +Z."""
    xp = namespace(q)
    w, z = q[..., 0], q[..., 3]
    sign = xp.where(w < 0, -1.0, 1.0)  # q and -q are one rotation; w >= 0 keeps the angle in [-pi, pi]
    return 2.0 * xp.atan2(sign * z, sign * w)


def turn(v: Any, cos: Any, sin: Any) -> Any:
    """Rotate vectors [..., 3] about +Z by the angle of cosine ``cos`` and sine ``sin`` (which broadcast
    against ``v[..., 0]``): the env computes them once per step for every vector it turns."""
    x, y = v[..., 0], v[..., 1]
    return last_axis([cos * x - sin * y, sin * x + cos * y, v[..., 2]])


def rotate_z(v: Any, angle: Any) -> Any:
    """Rotate vectors [..., 3] about +Z by ``angle`` (rad), which broadcasts against ``v[..., 0]``."""
    xp = namespace(v)
    return turn(v, xp.cos(angle), xp.sin(angle))


def to_heading(v: Any, heading: Any) -> Any:
    """World vectors into the heading frame of yaw ``heading``."""
    return rotate_z(v, -heading)


def dehead(q: Any, heading: Any = None) -> Any:
    """q with its heading removed (the swing, whose z component is 0), sign fixed so w >= 0; ``heading``:
    ``yaw(q)`` when the caller has it already."""
    xp = namespace(q)
    half = -0.5 * (yaw(q) if heading is None else heading)
    hw, hz = xp.cos(half)[..., None], xp.sin(half)[..., None]
    # (hw w - hz z, hw x - hz y, hw y + hz x, hw z + hz w) in three whole-array operations, bit for bit:
    # a product with -hz added is exactly the product with hz subtracted
    out = hw * q + hz * constant(DEHEAD_SIGNS, q) * reversed_components(q)
    return out * positive_w(out)


def local_quats(body_quat: Any, parent_index: Any) -> Any:
    """Each non-root body's orientation relative to its parent, [..., J-1, 4] (``parent_index``: an index
    array in the namespace of ``body_quat``)."""
    return conj_mul(gather(body_quat, parent_index[1:], axis=-2), body_quat[..., 1:, :])


def angle_between(a: Any, b: Any) -> Any:
    """Rotation angle (rad, in [0, pi]) of a^-1 b, elementwise over leading dims."""
    xp = namespace(a)
    dot = xp.abs(total(a * b, axis=-1))
    return 2.0 * xp.acos(xp.minimum(dot, 1.0))


def cross(a: Any, b: Any) -> Any:
    """``np.cross`` of vectors [..., 3], bit for bit (the same products and differences), without its
    axis handling, which costs more than the arithmetic on the env's small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return last_axis([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotate(q: Any, v: Any) -> Any:
    """Rotate vectors [..., 3] by unit quaternions [..., 4] (v' = q v q^-1)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def moved(array: np.ndarray, like: Any) -> Any:
    """A numpy table in the namespace and on the device of ``like``, floats in ``like``'s dtype: the
    env's precomputed tables go to the physics' device once. On numpy float64 it is ``array`` itself."""
    floating = np.issubdtype(array.dtype, np.floating)
    return namespace(like).asarray(array, dtype=like.dtype if floating else None, device=like.device)
