"""The per-frame humanoid state that PoseReg regresses, in the local heading frame (thesis ch. 7, digest §7.1.3).

``state_from_qpos(qpos, fps)`` turns a cmu08 qpos trajectory ``[T, 39]`` into states ``[T, 75]``:

======= ======= =====================================================================================
slice   size    meaning
======= ======= =====================================================================================
0       1       root height z, m
1:5     4       root orientation with its heading (yaw) removed, wxyz with w >= 0
5:37    32      hinge angles, rad (``qpos[7:]``)
37:40   3       root linear velocity in the heading frame, m/s: ``R(-yaw_t) (x_{t+1} - x_t) * fps``
40:43   3       root angular velocity in the heading frame, rad/s (its z is the yaw rate)
43:75   32      hinge velocities ``(q_{t+1} - q_t) * fps``, rad/s
======= ======= =====================================================================================

The heading (yaw) is :func:`anima.motion.rotations.heading_angle` of the root: the yaw of the root's +x axis
(a cmu08 body faces along its root's -y, so walking forward is a negative heading-frame y velocity).
Velocities are forward differences; the last frame repeats the one before. Nothing global (x, y, yaw) is in the
state, so it is the same wherever the wearer walks. :func:`qpos_from_state` goes back: it integrates the
heading-frame root velocities from a start position and yaw (the PoseReg baseline of the thesis, "root
velocities integrated"), so an estimate gets a world path.
"""

from __future__ import annotations

import numpy as np

from anima.motion.rotations import (
    angular_velocity,
    heading_angle,
    quat_conj,
    quat_from_axis_angle,
    quat_mul,
    quat_normalize,
    quat_positive,
    quat_rotate,
)

NUM_HINGES = 32
STATE_DIM = 1 + 4 + NUM_HINGES + 3 + 3 + NUM_HINGES
HEIGHT = slice(0, 1)
TILT = slice(1, 5)
ANGLES = slice(5, 5 + NUM_HINGES)
LINEAR = slice(37, 40)
ANGULAR = slice(40, 43)
HINGE_VEL = slice(43, 43 + NUM_HINGES)
Z_AXIS = np.array([0.0, 0.0, 1.0])


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    return quat_from_axis_angle(Z_AXIS, yaw)


def _forward_diff(x: np.ndarray, fps: float) -> np.ndarray:
    d = np.diff(x, axis=0) * fps
    return np.concatenate([d, d[-1:]], axis=0)


def state_from_qpos(qpos: np.ndarray, fps: float) -> np.ndarray:
    """States ``[T, 75]`` float32 of a qpos trajectory ``[T, 39]`` (see the module docstring); T >= 2."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != 7 + NUM_HINGES or len(qpos) < 2:
        raise ValueError(f"qpos must be [T >= 2, {7 + NUM_HINGES}], got {qpos.shape}")
    quat = quat_normalize(qpos[:, 3:7])
    unyaw = quat_conj(_yaw_quat(heading_angle(quat)))
    tilt = quat_positive(quat_mul(unyaw, quat))
    linear = quat_rotate(unyaw, _forward_diff(qpos[:, :3], fps))
    angular = quat_rotate(unyaw, quat_rotate(quat, angular_velocity(quat, 1.0 / fps)))  # local -> world -> heading
    angles = qpos[:, 7:]
    return np.concatenate([qpos[:, 2:3], tilt, angles, linear, angular, _forward_diff(angles, fps)],
                          axis=1).astype(np.float32)


def qpos_from_state(state: np.ndarray, fps: float, start_xy: np.ndarray | None = None,
                    start_yaw: float = 0.0) -> np.ndarray:
    """qpos ``[T, 39]`` from states ``[T, 75]``: height, tilt and angles as given, x, y and yaw integrated
    from the heading-frame velocities, starting at ``start_xy`` (default the origin) and ``start_yaw``."""
    state = np.asarray(state, dtype=np.float64)
    t = len(state)
    yaw = start_yaw + np.concatenate([[0.0], np.cumsum(state[:-1, ANGULAR][:, 2]) / fps])
    heading = _yaw_quat(yaw)
    step = quat_rotate(heading, state[:, LINEAR]) / fps
    xy = np.zeros(2) if start_xy is None else np.asarray(start_xy, dtype=np.float64)
    path = xy + np.concatenate([np.zeros((1, 2)), np.cumsum(step[:-1, :2], axis=0)])
    quat = quat_normalize(quat_mul(heading, quat_normalize(state[:, TILT])))
    return np.concatenate([path, state[:, HEIGHT], quat, state[:, ANGLES]], axis=1).reshape(t, 7 + NUM_HINGES)


def smooth_states(states: np.ndarray, sigma: float) -> np.ndarray:
    """States ``[T, 75]`` filtered over time by a Gaussian of std ``sigma`` frames (0: unchanged), the tilt
    quaternion renormalized (it stays near upright, so filtering its components is close to averaging)."""
    if sigma <= 0:
        return states
    from scipy.ndimage import gaussian_filter1d

    out = gaussian_filter1d(np.asarray(states, dtype=np.float64), sigma, axis=0, mode="nearest")
    out[:, TILT] = quat_normalize(out[:, TILT])
    return out.astype(np.float32)
