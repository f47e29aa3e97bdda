"""The imitation reward (DeepMimic-style terms, weights of the thesis code's RFC config) and the residual
force regularizers. Each term is a pure function of errors so it can be tested on a hand example.

    r = sum_i w_i r_i / sum_i w_i   over the terms below whose weight is > 0

    pose        r_p  = exp(-k_pose * sum_b (c_b * angle(q_b^-1 q^_b))^2)   local body rotations, c = 0.2 feet
    velocity    r_v  = exp(-k_vel * ||qdot_nr - qdot^_nr||^2)              joint velocities
    end effect. r_e  = exp(-k_ee * sum_e ||p_e - p^_e||^2)                 feet, wrists, head rel. root, heading frame
    root pose   r_rp = exp(-k_root_height (h - h^)^2 - k_root_quat angle(tilt, tilt^)^2)
    root vel.   r_rv = exp(-k_root_lin ||v - v^||^2 - k_root_ang ||w - w^||^2)  heading frame / root frame
    root pos.   r_g  = exp(-k_root_pos ||p_root - p^_root||^2)               global root position (drift)
    residual    r_vf = exp(-k_vf ||a~||^2)                                  normalized residual action
    contact pt. r_cp = exp(-k_contact_point sum_j ||e_j||^2)                explicit RFC only

The regularizer constants depend on the RFC mode, as in the thesis code (digest 2.1 (f)): implicit
w_vf 0.05, k_vf 1 on the 6-D root wrench; explicit w_vf 0.1, k_vf 20 on the forces, plus w_cp 0.1, k_cp 10 on
the contact points. The global root-position term is anima's addition (not in the thesis code): without
it nothing pulls a policy back onto the reference's path, and global MPJPE drifts 5-10x above the
root-relative one.

The imitation return the thesis plots excludes the regularizers: ``imitation`` normalizes the tracking
terms (``IMITATION_TERMS``) by their own weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from anima.config import option
from anima.sim.frames import cumulative_total, namespace, stack, total


@dataclass(frozen=True)
class RewardConfig:
    w_pose: float = option(0.5, "weight of the local body rotation term")
    w_vel: float = option(0.0, "weight of the joint velocity term")
    w_ee: float = option(0.3, "weight of the end-effector term")
    w_root_pose: float = option(0.05, "weight of the root height + tilt term")
    w_root_vel: float = option(0.1, "weight of the root velocity term")
    w_root_pos: float = option(0.1, "weight of the global root position term")
    w_residual_implicit: float = option(0.05, "weight of the residual wrench regularizer (rfc=implicit)")
    w_residual_explicit: float = option(0.1, "weight of the residual force regularizer (rfc=explicit)")
    w_contact_point: float = option(0.1, "weight of the contact point regularizer (rfc=explicit)")
    k_pose: float = option(2.0, "scale of the pose error")
    k_vel: float = option(0.005, "scale of the joint velocity error")
    k_ee: float = option(20.0, "scale of the end-effector error (m^-2)")
    k_root_height: float = option(300.0, "scale of the root height error (m^-2)")
    k_root_quat: float = option(300.0, "scale of the root tilt error (rad^-2)")
    k_root_lin: float = option(1.0, "scale of the root linear velocity error")
    k_root_ang: float = option(0.1, "scale of the root angular velocity error")
    k_root_pos: float = option(10.0, "scale of the global root position error (m^-2)")
    k_residual_implicit: float = option(1.0, "scale of the normalized residual wrench (rfc=implicit)")
    k_residual_explicit: float = option(20.0, "scale of the normalized residual forces (rfc=explicit)")
    k_contact_point: float = option(10.0, "scale of the contact point offsets (rfc=explicit)")
    foot_pose_weight: float = option(0.2, "per-body factor c_b on foot rotation errors")


# Every term broadcasts over leading (batch) dimensions and returns an array of rewards in (0, 1], in the
# namespace of its arguments (numpy arrays, or torch tensors on the env's device path).
def pose_reward(angle_err: Any, body_weight: Any, k: float) -> Any:
    """``angle_err`` [..., B] rotation angles (rad) of the local body rotations."""
    xp = namespace(angle_err)
    return xp.exp(-k * total((body_weight * angle_err) ** 2, axis=-1))


def velocity_reward(qvel_err: Any, k: float) -> Any:
    xp = namespace(qvel_err)
    return xp.exp(-k * total(qvel_err * qvel_err, axis=-1))


def end_effector_reward(ee_err: Any, k: float) -> Any:
    """``ee_err`` [..., E, 3] position errors (m)."""
    xp = namespace(ee_err)
    return xp.exp(-k * total(ee_err * ee_err, axis=(-2, -1)))


def root_pose_reward(height_err: Any, tilt_angle_err: Any, k_height: float, k_quat: float) -> Any:
    return namespace(height_err).exp(-k_height * height_err**2 - k_quat * tilt_angle_err**2)


def root_position_reward(pos_err: Any, k: float) -> Any:
    """``pos_err`` [..., 3] global root position error (m)."""
    xp = namespace(pos_err)
    return xp.exp(-k * total(pos_err * pos_err, axis=-1))


def root_velocity_reward(lin_err: Any, ang_err: Any, k_lin: float, k_ang: float) -> Any:
    xp = namespace(lin_err)
    lin, ang = total(lin_err * lin_err, axis=-1), total(ang_err * ang_err, axis=-1)
    return xp.exp(-k_lin * lin - k_ang * ang)


def residual_reward(residual_action: Any, k: float) -> Any:
    xp = namespace(residual_action)
    return xp.exp(-k * total(residual_action * residual_action, axis=-1))


class WeightedMean:
    """The weighted mean of the reward terms ``names`` that have a positive weight, summed in that order:
    a cumulative sum over the stacked terms, the same additions as a loop over them in three array
    operations, with the names, weights and their total fixed once."""

    def __init__(self, names: Sequence[str], weights: dict[str, float]):
        self.names = [name for name in names if weights.get(name, 0.0) > 0]
        self.weights = np.array([weights[name] for name in self.names])
        self.total = max(sum(weights[name] for name in self.names), 1e-12)
        self._scales: dict[tuple, Any] = {}  # the weights as a column per (dtype, device, ndim): made once

    def __call__(self, terms: dict[str, Any]) -> Any:
        if not self.names:
            return np.zeros(np.shape(next(iter(terms.values()), 0.0)))
        return self.partial_sums(terms)[-1] / self.total

    def partial_sums(self, terms: dict[str, Any]) -> Any:
        """The weighted sums [T, ...] of the first 1, 2, ..., T of the terms (names with positive weight, in
        order); the last row over the total weight is the mean. A mean over a leading part of these terms
        is another row of it (the env's imitation mean: the reward's first terms)."""
        stacked = stack([terms[name] for name in self.names])
        key = (stacked.dtype, stacked.device, stacked.ndim)
        if key not in self._scales:
            column = namespace(stacked).asarray(self.weights, dtype=stacked.dtype, device=stacked.device)
            self._scales[key] = column.reshape(-1, *(1,) * (stacked.ndim - 1))
        return cumulative_total(stacked * self._scales[key], axis=0)


def combine(terms: dict[str, np.ndarray], weights: dict[str, float]) -> np.ndarray:
    """Weighted mean of the terms with positive weight, in the order of ``terms``."""
    return WeightedMean(list(terms), weights)(terms)


IMITATION_TERMS = ("pose", "vel", "ee", "root_pose", "root_vel", "root_pos")
REWARD_TERMS = ("pose", "ee", "root_pose", "root_vel", "root_pos", "vel", "residual", "contact_point")  # env order


def term_weights(cfg: RewardConfig, rfc: str) -> dict[str, float]:
    """Weights per term name for an RFC mode (``none`` drops the regularizers)."""
    weights = {"pose": cfg.w_pose, "vel": cfg.w_vel, "ee": cfg.w_ee, "root_pose": cfg.w_root_pose,
               "root_vel": cfg.w_root_vel, "root_pos": cfg.w_root_pos}
    if rfc == "implicit":
        weights["residual"] = cfg.w_residual_implicit
    if rfc == "explicit":
        weights["residual"] = cfg.w_residual_explicit
        weights["contact_point"] = cfg.w_contact_point
    return weights


def residual_scale(cfg: RewardConfig, rfc: str) -> float:
    """k_vf of the residual regularizer for an RFC mode."""
    return cfg.k_residual_explicit if rfc == "explicit" else cfg.k_residual_implicit
