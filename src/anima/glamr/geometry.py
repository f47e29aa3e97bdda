"""Cameras, projection and the egocentric trajectory of GLAMR (thesis ch. 6, digest §6.1 Stage III).

Conventions: world Z up, meters. A camera is world-to-camera ``(R [3, 3], t [3])`` with ``x_cam = R x + t``
in the OpenCV convention (x right, y down, z forward); pixels ``u = K x_cam / z``.

The egocentric trajectory of a root path (positions ``tau [T, 3]``, rotations ``R_root [T, 3, 3]``):

    phi_t          heading (yaw of the root's +X axis about world +Z)
    (dx_t, dy_t) = Rz(-phi_{t-1}) (tau^xy_t - tau^xy_{t-1})     (t = 0: the initial xy itself)
    z_t          = tau^z_t
    dphi_t       = phi_t - phi_{t-1}                           (t = 0: the initial heading)
    eta_t        = Rz(-phi_t) R_root_t                         (the root's tilt with the heading removed)

As a network target it is the 11-vector ``(dx, dy, z, 6D(eta), cos dphi, sin dphi)``. ``ego_to_global``
inverts it (cumulative sums); both directions exist in numpy (data) and torch (losses, optimization).
"""

from __future__ import annotations

import numpy as np
import torch

from anima.motion.rotations import heading_angle, matrix_to_quat, quat_to_matrix

EGO_DIM = 11


# ---------------------------------------------------------------------------------------- cameras (numpy)
def look_at(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera ``(R [T, 3, 3], t [T, 3])`` of cameras at ``eye [T, 3]`` looking at ``target [T, 3]``
    with no roll (camera x axis horizontal)."""
    forward = target - eye
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    down = np.cross(forward, right)
    rot = np.stack([right, down, forward], axis=-2)  # rows: camera axes in world coordinates
    return rot, -np.einsum("tij,tj->ti", rot, eye)


def project(points: np.ndarray, rot: np.ndarray, trans: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Pixels ``[T, N, 2]`` of world points ``[T, N, 3]`` seen by cameras ``rot [T, 3, 3]``, ``trans [T, 3]``."""
    cam = np.einsum("tij,tnj->tni", rot, points) + trans[:, None]
    uvw = cam @ intrinsics.T
    return uvw[..., :2] / np.maximum(uvw[..., 2:], 1e-6)


def camera_centers(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """World positions ``[T, 3]`` of cameras ``(R, t)``: ``c = -R^T t``."""
    return -np.einsum("tji,tj->ti", rot, trans)


# -------------------------------------------------------------------------- egocentric trajectory (numpy)
def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotations ``[..., 3, 3]`` about +Z by ``angle [...]`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)


def global_to_ego(root_pos: np.ndarray, root_quat: np.ndarray) -> np.ndarray:
    """The 11-D egocentric trajectory ``[T, 11]`` of a root path (module docstring)."""
    phi = np.unwrap(heading_angle(root_quat))
    prev_phi = np.concatenate([[0.0], phi[:-1]])
    step = np.diff(root_pos[:, :2], axis=0, prepend=np.zeros((1, 2)))
    c, s = np.cos(prev_phi), np.sin(prev_phi)
    dxy = np.stack([c * step[:, 0] + s * step[:, 1], -s * step[:, 0] + c * step[:, 1]], -1)
    eta = np.einsum("tji,tjk->tik", rot_z(phi), quat_to_matrix(root_quat))
    dphi = phi - prev_phi
    return np.concatenate([dxy, root_pos[:, 2:], matrix_to_6d(eta), np.cos(dphi)[:, None], np.sin(dphi)[:, None]],
                          axis=-1)


def matrix_to_6d(rot: np.ndarray) -> np.ndarray:
    """The 6D rotation representation (first two columns, Zhou et al. 2019): ``[..., 3, 3]`` -> ``[..., 6]``."""
    return np.concatenate([rot[..., :, 0], rot[..., :, 1]], axis=-1)


def to_heading_frame(root_pos: np.ndarray, root_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path re-expressed so that frame 0 sits at xy = 0 with heading 0 (z and tilt unchanged)."""
    from anima.motion.rotations import quat_from_axis_angle, quat_mul

    phi0 = heading_angle(root_quat[0])
    undo = rot_z(-phi0)
    pos = (root_pos - np.array([root_pos[0, 0], root_pos[0, 1], 0.0])) @ undo.T
    q_undo = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), -phi0)
    return pos, quat_mul(np.broadcast_to(q_undo, root_quat.shape), root_quat)


def ego_to_global_np(ego: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`global_to_ego`: ``[T, 11]`` -> root positions ``[T, 3]`` and quaternions ``[T, 4]``."""
    pos, rot = ego_to_global(torch.as_tensor(ego, dtype=torch.float64))
    return pos.numpy(), matrix_to_quat(rot.numpy())


# -------------------------------------------------------------------------------------------- torch
def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """``[..., 6]`` -> ``[..., 3, 3]`` by Gram-Schmidt on the two columns (inverse of :func:`matrix_to_6d`)."""
    a, b = x[..., :3], x[..., 3:]
    c0 = torch.nn.functional.normalize(a, dim=-1)
    c1 = torch.nn.functional.normalize(b - (c0 * b).sum(-1, keepdim=True) * c0, dim=-1)
    return torch.stack([c0, c1, torch.cross(c0, c1, dim=-1)], dim=-1)


def rot_z_torch(angle: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([torch.stack([c, -s, zero], -1), torch.stack([s, c, zero], -1),
                        torch.stack([zero, zero, one], -1)], -2)


def ego_to_global(ego: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """EgoToGlobal: ``[..., T, 11]`` -> root positions ``[..., T, 3]`` and rotation matrices ``[..., T, 3, 3]``.

    The heading is the cumulative sum of ``dphi = atan2(sin, cos)``; each step's ``dxy`` is rotated by the
    previous frame's heading and summed.
    """
    dphi = torch.atan2(ego[..., 10], ego[..., 9])
    phi = torch.cumsum(dphi, dim=-1)
    prev_phi = torch.cat([torch.zeros_like(phi[..., :1]), phi[..., :-1]], dim=-1)
    c, s = torch.cos(prev_phi), torch.sin(prev_phi)
    dx, dy = ego[..., 0], ego[..., 1]
    xy = torch.cumsum(torch.stack([c * dx - s * dy, s * dx + c * dy], dim=-1), dim=-2)
    pos = torch.cat([xy, ego[..., 2:3]], dim=-1)
    rot = rot_z_torch(phi) @ rot6d_to_matrix(ego[..., 3:9])
    return pos, rot


def project_torch(points: torch.Tensor, rot: torch.Tensor, trans: torch.Tensor, intrinsics: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixels ``[..., T, N, 2]`` and camera depths ``[..., T, N]`` of points ``[..., T, N, 3]``."""
    cam = torch.einsum("...ij,...nj->...ni", rot, points) + trans[..., None, :]
    depth = cam[..., 2]
    uv = cam[..., :2] / depth.clamp(min=1e-3)[..., None]
    return uv * intrinsics[[0, 1], [0, 1]] + intrinsics[:2, 2], depth
