"""Joint control and residual forces, as pure functions on MuJoCo's model and data.

- PD control runs in MuJoCo itself (position actuators with kp, kv = kd and torque limits; with the
  implicitfast integrator the damping is integrated implicitly), so a policy step is one ``mj_step`` call
  with ``nstep`` substeps and no Python per substep.
- Stable PD (Tan et al. 2011) is offered for parity with the thesis: it predicts the next-substep
  state and needs the mass matrix, so it runs in Python once per substep.
- Residual forces (RFC, Yuan & Kitani 2020): ``implicit`` is a 6-D wrench on the root DoFs; ``explicit``
  puts M forces at learned contact points on chosen bodies. Both are written to ``qfrc_applied`` once per
  policy step and held constant over its substeps.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from anima.sim import frames


def stable_pd_torque(model: mujoco.MjModel, data: mujoco.MjData, target: np.ndarray, kp: np.ndarray,
                     kd: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Stable PD torques [nv - 6] for the hinges (root DoFs unactuated).

    qpos_err = q + qdot dt - u; solve (M + Kd dt) qdd = -C - Kp qpos_err - Kd qdot;
    tau = -kp qpos_err - kd (qdot + qdd dt), clipped to the torque limits.
    """
    dt = model.opt.timestep
    nv = model.nv
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, mass)
    kp_full = np.concatenate([np.zeros(6), kp])
    kd_full = np.concatenate([np.zeros(6), kd])
    qvel = data.qvel
    pos_err = np.concatenate([np.zeros(6), data.qpos[7:] + qvel[6:] * dt - target])
    rhs = -data.qfrc_bias - kp_full * pos_err - kd_full * qvel
    qacc = np.linalg.solve(mass + np.diag(kd_full * dt), rhs)
    tau = -kp * pos_err[6:] - kd * (qvel[6:] + qacc[6:] * dt)
    return np.clip(tau, -limit, limit)


def implicit_residual_wrench(action: Any, root_quat: Any, scale: float) -> Any:
    """The root generalized force [..., 6] from normalized 6-D residual actions [..., 6] (numpy arrays or
    torch tensors).

    Force: given in the heading frame, rotated to world (qfrc of a free joint's linear DoFs is world).
    Torque: in the root's local frame, which is the frame of a free joint's angular DoFs.
    """
    xp = frames.namespace(action)
    eta = xp.asarray(action) * scale
    return xp.concat([frames.rotate_z(eta[..., :3], frames.yaw(root_quat)), eta[..., 3:6]], axis=-1)


def apply_explicit_residual_forces(model: mujoco.MjModel, data: mujoco.MjData, body_ids: np.ndarray,
                                   action: np.ndarray, scale: float, point_scale: float) -> None:
    """Add M residual forces to ``data.qfrc_applied``; ``action`` is [M, 6] = (contact point, force), both in
    the body's frame (point in units of ``point_scale`` meters, force in units of ``scale`` newtons)."""
    for k, body in enumerate(body_ids):
        rot = data.xmat[body].reshape(3, 3)
        point = data.xpos[body] + rot @ (action[k, :3] * point_scale)
        force = rot @ (action[k, 3:6] * scale)
        mujoco.mj_applyFT(model, data, force, np.zeros(3), point, int(body), data.qfrc_applied)
