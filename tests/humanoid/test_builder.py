import mujoco
import numpy as np
import pytest

from anima.humanoid import PRESETS, build_humanoid, load_preset, motion_to_qpos, qpos_to_qvel, retarget


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_compile_and_step(name):
    h = build_humanoid(load_preset(name))
    data = mujoco.MjData(h.model)
    data.qpos[2] = 1.2
    for _ in range(100):
        mujoco.mj_step(h.model, data)
    assert np.all(np.isfinite(data.qpos))
    assert 45.0 < h.model.body_mass.sum() < 90.0  # kg, density 1000 on capsules
    assert h.model.nu == h.model.nv - 6


def test_thesis_humanoid_has_20_bodies_38_dofs():
    h = build_humanoid(load_preset("cmu08"))
    assert h.model.nbody - 1 == 20 and h.model.nv == 38


def _fk_error(motion):
    h = build_humanoid(motion.skeleton)
    data = mujoco.MjData(h.model)
    fk = motion.global_positions()
    err = 0.0
    for t, q in enumerate(motion_to_qpos(motion)):
        data.qpos[:] = q
        mujoco.mj_kinematics(h.model, data)
        err = max(err, np.abs(data.xpos[h.body_ids] - fk[t]).max())
    return err


def test_mujoco_body_positions_equal_motion_fk_on_every_frame(walk):
    assert _fk_error(walk) < 1e-3  # meters
    assert _fk_error(retarget(walk, load_preset("cmu08"))) < 1e-3


def test_fk_equality_on_bvh_and_deepmimic(data_dir):
    from anima.motion import load_motion

    bvh = load_motion(data_dir / "mocap/cmu_bvh_iclone/subjects/002/002_01.bvh").slice(0, 30)
    dm = load_motion(data_dir / "mocap/deepmimic/motions/humanoid3d_cartwheel.txt")
    assert _fk_error(bvh) < 1e-3
    assert _fk_error(dm) < 1e-3


def test_pd_actuator_torque_matches_formula():
    h = build_humanoid(load_preset("cmu08"))
    m, d = h.model, mujoco.MjData(h.model)
    rng = np.random.default_rng(0)
    d.qpos[7:] = rng.uniform(-0.3, 0.3, m.nv - 6)
    d.qvel[6:] = rng.uniform(-1, 1, m.nv - 6)
    d.ctrl[:] = rng.uniform(-0.3, 0.3, m.nu)
    mujoco.mj_forward(m, d)
    tau = h.kp * (d.ctrl - d.qpos[7:]) - h.kd * d.qvel[6:]
    assert np.allclose(d.actuator_force, np.clip(tau, -h.torque_limit, h.torque_limit))


def test_qvel_finite_differences_integrate_back(walk):
    motion = walk.resample(30)
    h = build_humanoid(motion.skeleton)
    qpos = motion_to_qpos(motion)
    qvel = qpos_to_qvel(h.model, qpos, motion.fps)
    fwd = np.zeros(h.model.nv)
    mujoco.mj_differentiatePos(h.model, fwd, 1 / 30, qpos[10], qpos[11])
    mid = 0.5 * (fwd + (lambda v: (mujoco.mj_differentiatePos(h.model, v, 1 / 30, qpos[9], qpos[10]), v)[1])(
        np.zeros(h.model.nv)))
    assert np.allclose(qvel[10], mid)
    # linear root velocity is the world-frame displacement rate
    assert np.allclose(qvel[10, :3], (qpos[11, :3] - qpos[9, :3]) * 15.0, atol=1e-9)
