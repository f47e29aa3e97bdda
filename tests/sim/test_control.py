"""PD / stable PD torques and residual forces against the physics they promise."""

import mujoco
import numpy as np
import pytest

from anima.humanoid import HumanoidConfig, build_humanoid, load_preset
from anima.sim.control import apply_explicit_residual_forces, implicit_residual_wrench, stable_pd_torque


@pytest.fixture(scope="module")
def floating():
    """The thesis humanoid in zero gravity, high above the floor, at rest in a bent pose."""
    h = build_humanoid(load_preset("cmu08"), HumanoidConfig(actuators=False))
    h.model.opt.gravity[:] = 0.0
    return h


def _state(h, seed=0):
    d = mujoco.MjData(h.model)
    rng = np.random.default_rng(seed)
    d.qpos[2] = 3.0
    d.qpos[3:7] = [np.cos(0.4), 0, 0, np.sin(0.4)]  # yaw 0.8 rad
    d.qpos[7:] = rng.uniform(-0.4, 0.4, h.model.nv - 6)
    d.qvel[6:] = rng.uniform(-1, 1, h.model.nv - 6)
    mujoco.mj_forward(h.model, d)
    return d


def test_stable_pd_solves_its_own_implicit_equation(floating):
    h, m = floating, floating.model
    d = _state(h)
    target = d.qpos[7:] + 0.1
    big = np.full(m.nv - 6, 1e9)  # no clipping: check the algebra
    tau = stable_pd_torque(m, d, target, h.kp, h.kd, big)
    d.qfrc_applied[6:] = tau
    mujoco.mj_forward(m, d)
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    dt = m.opt.timestep
    kd = np.concatenate([np.zeros(6), h.kd])
    kp = np.concatenate([np.zeros(6), h.kp])
    err = np.concatenate([np.zeros(6), d.qpos[7:] + d.qvel[6:] * dt - target])
    rhs = -d.qfrc_bias - kp * err - kd * d.qvel
    # the acceleration MuJoCo produces with these torques is the one stable PD predicted
    assert np.allclose((mass + np.diag(kd * dt)) @ d.qacc, rhs, rtol=1e-6, atol=1e-6)
    # with kd = 0 it is plain PD on the predicted position
    tau0 = stable_pd_torque(m, d, target, h.kp, np.zeros_like(h.kd), big)
    assert np.allclose(tau0, -h.kp * (d.qpos[7:] + d.qvel[6:] * dt - target))
    clipped = stable_pd_torque(m, d, target, h.kp, h.kd, h.torque_limit)
    assert np.all(np.abs(clipped) <= h.torque_limit + 1e-9)


def test_implicit_root_force_accelerates_the_center_of_mass_by_f_over_m(floating):
    h, m = floating, floating.model
    d = _state(h)
    d.qvel[:] = 0.0
    wrench = implicit_residual_wrench(np.array([0.5, 0.0, 0.0, 0, 0, 0]), d.qpos[3:7], scale=100.0)
    # 50 N forward in the heading frame is along (cos 0.8, sin 0.8) in the world
    assert np.allclose(wrench[:3], 50.0 * np.array([np.cos(0.8), np.sin(0.8), 0.0]))
    d.qfrc_applied[:6] = wrench
    mujoco.mj_forward(m, d)
    mujoco.mj_rnePostConstraint(m, d)  # fills cacc: spatial accelerations of the bodies
    total = m.body_subtreemass[1]
    # the center-of-mass acceleration is the force over the total mass (internal forces cancel)
    com_acc = sum(m.body_mass[b] * _point_acc(m, d, b) for b in range(1, m.nbody)) / total
    assert np.allclose(com_acc, wrench[:3] / total, atol=1e-6)


def _point_acc(m, d, body):
    """Linear acceleration of a body's center of mass at zero velocity (from cacc, about subtree_com[0])."""
    ang, lin = d.cacc[body, :3], d.cacc[body, 3:]
    offset = d.xipos[body] - d.subtree_com[m.body_rootid[body]]
    return lin + np.cross(ang, offset)


def test_explicit_force_is_the_jacobian_transpose_of_the_world_force(floating):
    h, m = floating, floating.model
    d = _state(h)
    body = h.body_id("lfoot")
    action = np.array([[0.5, 0.0, -0.5, 0.2, -0.1, 0.3]])
    d.qfrc_applied[:] = 0.0
    apply_explicit_residual_forces(m, d, np.array([body]), action, scale=100.0, point_scale=0.2)
    rot = d.xmat[body].reshape(3, 3)
    point = d.xpos[body] + rot @ (action[0, :3] * 0.2)
    force = rot @ (action[0, 3:] * 100.0)
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jacp, None, point, body)
    assert np.allclose(d.qfrc_applied, jacp.T @ force)
