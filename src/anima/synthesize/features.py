"""The kinematic policy's feature space: a cmu08 clip <-> per-frame feature vectors, exactly invertible.

Frame ``t >= 1`` of a clip becomes one vector of ``ROOT_FEATURES + D`` values (``D`` = the humanoid's hinge
count, 32 on cmu08):

- ``height``: root height ``z_t`` (m);
- ``tilt_x, tilt_y``: the root's tilt, i.e. the swing of the swing-twist decomposition
  ``q_t = R_z(theta_t) * S_t`` about world Z, as the rotation vector ``(x, y, 0)`` of ``S_t`` (rad);
- ``vel_fwd, vel_side``: horizontal root velocity ``(p_t - p_{t-1}) * fps`` in the heading frame of frame
  ``t - 1``, i.e. rotated by ``R_z(-theta_{t-1})`` (m/s);
- ``yaw_rate``: ``wrap(theta_t - theta_{t-1}) * fps`` (rad/s), the only part of the root angular velocity
  that the tilt of consecutive frames does not already fix;
- the hinge angles ``qpos[7:]`` (rad), unwrapped over time (a 2 pi jump between frames is the same pose)
  and shifted per clip by a multiple of 2 pi so their mean lies in ``(-pi, pi]``.

The heading ``theta`` is the swing-twist twist angle ``2 atan2(q_z, q_w)``, which equals the yaw of the
body's forward axis when the root is upright. :func:`features_to_qpos` integrates the velocities back from
a start position and heading, so ``features_to_qpos(clip_features(m), *start_of(m))`` reproduces the
clip's ``qpos[1:]`` (up to float error, and up to the 2 pi shifts of the hinge angles).
"""

from __future__ import annotations

import numpy as np

from anima.motion.motion import Motion
from anima.motion.rotations import quat_mul, quat_positive, quat_to_rotvec, rotvec_to_quat

ROOT_FEATURES = ("height", "tilt_x", "tilt_y", "vel_fwd", "vel_side", "yaw_rate")
HEIGHT, TILT, VEL, YAW_RATE = 0, slice(1, 3), slice(3, 5), 5
NUM_ROOT = len(ROOT_FEATURES)


def feature_names(dof_names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The name of every feature column: the root features, then the hinge names."""
    return (*ROOT_FEATURES, *dof_names)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles mapped to ``[-pi, pi)``."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _yaw_quat(theta: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(theta)
    return np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], axis=-1)


def twist_heading(quat: np.ndarray) -> np.ndarray:
    """Twist angle about world Z of ``quat [..., 4]`` (wxyz): ``q = R_z(theta) * S`` with S's axis horizontal."""
    return 2.0 * np.arctan2(quat[..., 3], quat[..., 0])


def _rotate_z(theta: np.ndarray, xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def continuous_angles(angles: np.ndarray) -> np.ndarray:
    """Hinge angles ``[T, D]`` unwrapped over time, each column shifted by 2 pi k to a mean in ``(-pi, pi]``."""
    unwrapped = np.unwrap(np.asarray(angles, dtype=np.float64), axis=0)
    turns = np.round(unwrapped.mean(axis=0) / (2 * np.pi))
    return unwrapped - 2 * np.pi * turns


def root_features(root_pos: np.ndarray, root_quat: np.ndarray, fps: float) -> np.ndarray:
    """``[T - 1, NUM_ROOT]`` root features of frames ``1..T-1`` (module docstring)."""
    theta = twist_heading(root_quat)
    swing = quat_mul(_yaw_quat(-theta), root_quat)
    tilt = quat_to_rotvec(quat_positive(swing))[..., :2]
    step = root_pos[1:, :2] - root_pos[:-1, :2]
    vel = _rotate_z(-theta[:-1], step) * fps
    yaw_rate = wrap_angle(np.diff(theta)) * fps
    return np.concatenate([root_pos[1:, 2:3], tilt[1:], vel, yaw_rate[:, None]], axis=1)


def qpos_features(qpos: np.ndarray, fps: float) -> np.ndarray:
    """``[T - 1, NUM_ROOT + D]`` float32 features of frames ``1..T-1`` of a qpos sequence ``[T, 7 + D]``."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[0] < 2 or qpos.shape[1] <= 7:
        raise ValueError(f"qpos must be [T >= 2, 7 + D] (free joint, then hinges), got shape {qpos.shape}")
    root = root_features(qpos[:, :3], qpos[:, 3:7], fps)
    angles = continuous_angles(qpos[:, 7:])[1:]
    return np.concatenate([root, angles], axis=1).astype(np.float32)


def clip_features(motion: Motion) -> np.ndarray:
    """:func:`qpos_features` of a clip (module docstring)."""
    if motion.num_frames < 2:
        raise ValueError(f"{motion.name}: a clip needs 2 frames for velocities, got {motion.num_frames}")
    return qpos_features(np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1), motion.fps)


def start_of(motion: Motion) -> tuple[np.ndarray, float]:
    """The integration start of :func:`clip_features`: frame 0's root position ``[3]`` and heading."""
    return motion.root_pos[0].copy(), float(twist_heading(motion.root_quat[0]))


def features_to_qpos(features: np.ndarray, start_pos: np.ndarray, start_heading: float, fps: float) -> np.ndarray:
    """Integrate features ``[T, NUM_ROOT + D]`` from the frame before them into a qpos sequence ``[T, 7 + D]``.

    ``start_pos [3]`` and ``start_heading`` (rad) are the root of the frame just before ``features[0]``
    (e.g. the last observed frame of a forecast). Positions accumulate ``R_z(theta_{t-1}) v_t / fps``,
    headings ``yaw_rate_t / fps``; the root height is read directly; the root quaternion is
    ``R_z(theta_t) * S(tilt_t)``. The layout is MuJoCo's free joint then hinges: ``[x, y, z, qw, qx, qy, qz,
    hinges...]``.
    """
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or features.shape[1] <= NUM_ROOT:
        raise ValueError(f"features must be [T, {NUM_ROOT} + D], got shape {features.shape}")
    yaw_steps = features[:, YAW_RATE] / fps
    theta_after = start_heading + np.cumsum(yaw_steps)
    theta_before = np.concatenate([[start_heading], theta_after[:-1]])
    steps = _rotate_z(theta_before, features[:, VEL]) / fps
    xy = np.asarray(start_pos, dtype=np.float64)[:2] + np.cumsum(steps, axis=0)
    tilt = np.concatenate([features[:, TILT], np.zeros((len(features), 1))], axis=1)
    quat = quat_mul(_yaw_quat(theta_after), rotvec_to_quat(tilt))
    return np.concatenate([xy, features[:, HEIGHT : HEIGHT + 1], quat, features[:, NUM_ROOT:]], axis=1)


def turned_to(qpos: np.ndarray, xy: np.ndarray, heading: float) -> np.ndarray:
    """A qpos sequence ``[T, 7 + D]`` turned about world Z and moved so that its last frame's root stands at
    ``xy [2]`` with heading ``heading`` (rad); heights, tilts and hinges are kept, so its features are too."""
    qpos = np.array(qpos, dtype=np.float64)
    turn = heading - float(twist_heading(qpos[-1, 3:7]))
    qpos[:, :2] = _rotate_z(np.float64(turn), qpos[:, :2] - qpos[-1, :2]) + np.asarray(xy, dtype=np.float64)[:2]
    qpos[:, 3:7] = quat_mul(_yaw_quat(np.full(len(qpos), turn)), qpos[:, 3:7])
    return qpos
