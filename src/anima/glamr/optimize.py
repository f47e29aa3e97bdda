"""Stage IV, global optimization of cameras and egocentric trajectories (thesis ch. 6, digest §6.1).

Variables, per sample ``b`` of a batch: the egocentric trajectory ``psi [B, T]`` (dx, dy, z, 6D tilt, heading
change as an angle) and per-frame cameras, held as the root's pose in the camera frame (6D rotation
``R_c R_root``, position ``R_c tau + t_c``; the world extrinsics follow from the trajectory, see
:func:`optimize`). The first frame's xy and heading (the world gauge) are not optimized. Body poses stay as
the infiller gave them, so the joints are ``X_t = R_root_t L_t + tau_t`` with the root-frame joints ``L``
fixed. The energy (every residual divided by a scale of its expected size, so weights near 1 balance):

    E = w_2d   mean_{visible t, j, conf >= 0.3} conf * ||Pi(C_t X_tj) - x~_tj||^2 / s_px^2
      + w_rot  mean_{visible t} ||R_c,t R_root,t - R~_t||_F^2 / s_rot^2                      (E_traj, rotation)
      + w_trans mean_{visible t} ||R_c,t tau_t + t_c,t - tau~_t||^2 / s_trans^2                (E_traj, translation)
      + w_reg  mean_t sum_k ((psi_tk - psi^_tk) / s_k)^2     (E_reg; t >= 1 for dxy and dphi: the initial xy and
                                                                     heading are the world gauge, left free)
      + w_smooth mean_t (||D^k R_c,t||_F^2 + ||D^k c_t||^2) / s_cam^2                            (E_cam, smoothness)
      + w_roll mean_t (x-axis of camera t . world up)^2 / s_roll^2                             (E_cam, uprightness)

``D^k`` is the k-th finite difference over frames, ``k = cfg.cam_smooth_order``: 1 as in the thesis (a camera
that stands still is the most likely), 2 for cameras that move at a steady pace (their velocity is free, only
changes of it cost). E_cam's uprightness is written as a roll penalty (the camera's x axis horizontal)
instead of the thesis's ``<C^y, Y>``, which would also push the pitch to zero although filming cameras tilt (a
[decide] of digest §6.7). Cameras start from ``C_t = T~_t T_t^-1`` (the estimate composed with the predicted
world pose) on visible frames, interpolated across hidden ones. Two Adam stages as in the digest's [code] table: cameras
only, then cameras and trajectories.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from anima.glamr.config import OptimConfig
from anima.glamr.geometry import ego_to_global, matrix_to_6d, rot6d_to_matrix
from anima.motion.rotations import matrix_to_quat, quat_continuous, quat_to_matrix, slerp

KEYPOINT_MIN_CONF = 0.3


def _interp_cameras(rot: np.ndarray, trans: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fill cameras on frames where ``known`` is False: camera centres linearly, rotations by slerp, ends held."""
    t = np.arange(len(rot))
    idx = np.flatnonzero(known)
    centers = -np.einsum("tji,tj->ti", rot, trans)
    centers = np.stack([np.interp(t, idx, centers[idx, k]) for k in range(3)], axis=1)
    quat = quat_continuous(matrix_to_quat(rot[idx]))
    pos = np.interp(t, idx, np.arange(len(idx)))
    i0 = np.floor(pos).astype(int)
    i1 = np.minimum(i0 + 1, len(idx) - 1)
    rot_all = quat_to_matrix(slerp(quat[i0], quat[i1], pos - i0))
    return rot_all, -np.einsum("tij,tj->ti", rot_all, centers)


def initial_cameras(root_pos: np.ndarray, root_rot: np.ndarray, est_pos: np.ndarray, est_quat: np.ndarray,
                    visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera ``(R [T, 3, 3], t [T, 3])`` that map the predicted world root onto the estimates."""
    rot = np.zeros_like(root_rot)
    trans = np.zeros_like(root_pos)
    v = visible
    rot[v] = quat_to_matrix(est_quat[v]) @ np.swapaxes(root_rot[v], -1, -2)
    trans[v] = est_pos[v] - np.einsum("tij,tj->ti", rot[v], root_pos[v])
    return _interp_cameras(rot, trans, visible)


def _ego_angle_form(ego: torch.Tensor) -> dict[str, torch.Tensor]:
    return {"dxy": ego[..., :2], "z": ego[..., 2:3], "tilt": ego[..., 3:9],
            "dphi": torch.atan2(ego[..., 10:11], ego[..., 9:10])}


def _ego_from_angle_form(p: dict[str, torch.Tensor]) -> torch.Tensor:
    return torch.cat([p["dxy"], p["z"], p["tilt"], torch.cos(p["dphi"]), torch.sin(p["dphi"])], dim=-1)


@dataclasses.dataclass
class Problem:
    """Inputs of one batched optimization: ``B`` rows (samples of one or more sequences), ``T`` frames
    (shorter sequences padded at the end, ``valid`` False there), ``J`` joints; torch float32."""

    local_joints: torch.Tensor  # [B, T, J, 3] root-frame joints of the infilled bodies
    ego: torch.Tensor  # [B, T, 11] predicted egocentric trajectories
    kp2d: torch.Tensor  # [B, T, J, 2]
    kp_weight: torch.Tensor  # [B, T, J] confidence on visible frames with conf >= 0.3, else 0
    est_rot: torch.Tensor  # [B, T, 3, 3] camera-frame root rotation estimates (anything where hidden)
    est_pos: torch.Tensor  # [B, T, 3]
    visible: torch.Tensor  # [B, T] float, 1 on visible frames
    valid: torch.Tensor  # [B, T] float, 1 on real (not padded) frames
    intrinsics: torch.Tensor  # [B, 3, 3]


def stack_problems(problems: list[Problem]) -> Problem:
    """One batch from several problems, frames padded at the end to the longest (``valid`` = 0 there)."""
    t = max(p.valid.shape[1] for p in problems)

    def pad(x: torch.Tensor) -> torch.Tensor:
        if x.ndim < 2 or x.shape[1] == t:
            return x
        extra = torch.zeros((x.shape[0], t - x.shape[1], *x.shape[2:]), dtype=x.dtype)
        return torch.cat([x, extra], dim=1)

    fields = [f.name for f in dataclasses.fields(Problem)]
    cat = {n: torch.cat([pad(getattr(p, n)) if n != "intrinsics" else getattr(p, n) for p in problems]) for n in fields}
    return Problem(**cat)


def _masked_mean(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Weighted mean over each row's frames (and joints), summed over rows: rows never interact, so with Adam
    (per-parameter steps) a batched optimization gives each row the result it would get alone."""
    dims = tuple(range(1, x.ndim))
    return ((x * w).sum(dims) / w.sum(dims).clamp(min=1e-6)).sum()


def _differences(x: torch.Tensor, valid: torch.Tensor, order: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Finite differences of ``order`` along the frames of ``x [B, T, ...]`` and the mask ``[B, T - order]`` of
    those whose frames are all valid."""
    for _ in range(order):
        x, valid = x[:, 1:] - x[:, :-1], valid[:, 1:] * valid[:, :-1]
    return x, valid


def energy(cfg: OptimConfig, prob: Problem, traj: dict[str, torch.Tensor], cam_rot6: torch.Tensor,
           cam_trans: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """The energy of the module docstring for a trajectory and world-to-camera extrinsics (6D rotation,
    translation); returns (scalar, terms)."""
    pos, rot = ego_to_global(_ego_from_angle_form(traj))
    cam_rot = rot6d_to_matrix(cam_rot6)
    rel_pos = torch.einsum("btij,btj->bti", cam_rot, pos) + cam_trans
    return _energy(cfg, prob, traj, pos, cam_rot @ rot, rel_pos, cam_rot)


def _energy(cfg: OptimConfig, prob: Problem, traj: dict[str, torch.Tensor], pos: torch.Tensor, rel_rot: torch.Tensor,
            rel_pos: torch.Tensor, cam_rot: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """:func:`energy` from the root positions ``pos`` of ``traj``, the root's camera-frame pose ``(rel_rot =
    R_c R_root, rel_pos = R_c tau + t_c)`` and the camera rotations ``R_c``. The data terms see the relative
    pose only, and the camera centres are ``tau - R_c^T rel_pos``: no difference of large world coordinates."""
    cam = torch.einsum("btij,btnj->btni", rel_rot, prob.local_joints) + rel_pos[..., None, :]
    k = prob.intrinsics
    uv = cam[..., :2] / cam[..., 2:].clamp(min=1e-3) * k[:, None, None, [0, 1], [0, 1]] + k[:, None, None, :2, 2]
    e2d = _masked_mean(((uv - prob.kp2d) / cfg.s_px).pow(2).sum(-1), prob.kp_weight)
    vis, valid = prob.visible, prob.valid
    e_rot = _masked_mean(((rel_rot - prob.est_rot) / cfg.s_rot).pow(2).sum((-1, -2)), vis)
    e_trans = _masked_mean(((rel_pos - prob.est_pos) / cfg.s_trans).pow(2).sum(-1), vis)
    ref = _ego_angle_form(prob.ego)
    scales = {"dxy": cfg.s_dxy, "z": cfg.s_z, "tilt": cfg.s_tilt, "dphi": cfg.s_dphi}
    after_first = valid.clone()
    after_first[:, 0] = 0.0  # the initial xy and heading are the world gauge: free (height and tilt are not)
    masks = {"dxy": after_first, "z": valid, "tilt": valid, "dphi": after_first}
    e_reg = sum(_masked_mean(((traj[k] - ref[k]) / s).pow(2).sum(-1), masks[k]) for k, s in scales.items())
    centers = pos - torch.einsum("btji,btj->bti", cam_rot, rel_pos)
    change, both = _differences(cam_rot, valid, cfg.cam_smooth_order)
    change = change.pow(2).sum((-1, -2)) + _differences(centers, valid, cfg.cam_smooth_order)[0].pow(2).sum(-1)
    e_smooth = _masked_mean(change, both) / cfg.s_cam**2
    e_roll = _masked_mean((cam_rot[..., 0, 2] / cfg.s_roll).pow(2), valid)
    terms = {"2d": e2d, "rot": e_rot, "trans": e_trans, "reg": e_reg, "smooth": e_smooth, "roll": e_roll}
    weights = {"2d": cfg.w_2d, "rot": cfg.w_rot, "trans": cfg.w_trans, "reg": cfg.w_reg, "smooth": cfg.w_smooth,
               "roll": cfg.w_roll}
    total = sum(weights[k] * terms[k] for k in terms)
    return total, {k: float(v.detach()) for k, v in terms.items()}


def _freeze_gauge(traj: dict[str, torch.Tensor]) -> None:
    """Zero the gradient of the first frame's xy and heading: moving them moves the whole solution rigidly (the
    cameras are carried along), so their gradient is round-off, which Adam would turn into lr-sized steps."""
    for key in ("dxy", "dphi"):
        if traj[key].grad is not None:
            traj[key].grad[:, 0] = 0.0


def optimize(cfg: OptimConfig, prob: Problem, cam_rot: np.ndarray, cam_trans: np.ndarray, progress: bool = False
             ) -> tuple[torch.Tensor, dict[str, float]]:
    """Run both stages from initial cameras ``[B, T, 3, 3]``, ``[B, T, 3]``; returns the optimized egocentric
    trajectories ``[B, T, 11]`` and the final energy terms.

    The variables are the trajectory and each camera *relative to the root* (the root's camera-frame rotation
    and position), not the world extrinsics: the 2D and camera-frame terms then depend on the relative poses
    only, and moving the trajectory carries the cameras along. With world extrinsics as variables, a rotation
    turned each camera about the world origin (metres away from the person) and every trajectory step had to
    be matched by the cameras of all later frames, so 450 Adam steps did not come near the minimum.
    """
    from tqdm import tqdm

    traj = {k: v.detach().clone().requires_grad_(True) for k, v in _ego_angle_form(prob.ego).items()}
    pos0, rot0 = ego_to_global(prob.ego)
    rot_c, trans_c = torch.tensor(cam_rot, dtype=torch.float32), torch.tensor(cam_trans, dtype=torch.float32)
    rel6 = torch.as_tensor(matrix_to_6d((rot_c @ rot0).numpy())).requires_grad_(True)
    rel_pos = (torch.einsum("btij,btj->bti", rot_c, pos0) + trans_c).requires_grad_(True)
    stages = [([rel6, rel_pos], cfg.lr_cam, cfg.iters_cam),
              ([rel6, rel_pos, *traj.values()], cfg.lr_all, cfg.iters_all)]
    terms: dict[str, float] = {}
    bar = tqdm(total=cfg.iters_cam + cfg.iters_all, desc="global optimization", disable=not progress, leave=False)
    for params, lr, iters in stages:
        opt = torch.optim.Adam(params, lr=lr)
        for _ in range(iters):
            pos, rot = ego_to_global(_ego_from_angle_form(traj))
            rel_rot = rot6d_to_matrix(rel6)
            total, terms = _energy(cfg, prob, traj, pos, rel_rot, rel_pos, rel_rot @ rot.transpose(-1, -2))
            opt.zero_grad()
            total.backward()
            _freeze_gauge(traj)
            opt.step()
            bar.update()
    bar.close()
    return _ego_from_angle_form({k: v.detach() for k, v in traj.items()}), terms
