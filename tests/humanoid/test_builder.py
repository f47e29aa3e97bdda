import mujoco
import numpy as np
import pytest

from anima.humanoid import (
    PRESETS,
    build_humanoid,
    build_spec,
    load_preset,
    motion_to_qpos,
    qpos_to_qvel,
    retarget,
    scale_segments,
    segment_lengths,
)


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


def _capsule_length(model, body: str) -> float:
    """The capsule axis length of ``body``'s geom as MuJoCo compiled it (2 x its half-length)."""
    return 2.0 * float(model.geom_size[model.body(body).geomadr[0], 1])


def test_scaled_segments_are_built_with_the_asked_lengths():
    base = load_preset("cmu08")
    asked = {"lfemur": 0.43, "ltibia": 0.36, "rhumerus": 0.25, "root": 0.6}  # root: a factor, not a length
    lengths = segment_lengths(base)
    factors = {n: (v if n == "root" else v / lengths[n]) for n, v in asked.items()}
    scaled = scale_segments(base, factors)
    model = build_humanoid(scaled).model
    for name in ("lfemur", "ltibia", "rhumerus"):
        assert _capsule_length(model, name) == pytest.approx(asked[name], abs=1e-9)
        child = base.children(base.index(name))[0]  # the next body sits at the bone's end
        assert np.linalg.norm(model.body(base.names[child]).pos) == pytest.approx(asked[name], abs=1e-9)
    for name in ("rfemur", "rtibia", "lhumerus"):  # the other side is untouched
        assert _capsule_length(model, name) == pytest.approx(lengths[name], abs=1e-9)
    hips = [model.body(n).pos for n in ("lfemur", "rfemur")]
    old = build_humanoid(base).model
    assert np.allclose(hips, [0.6 * old.body(n).pos for n in ("lfemur", "rfemur")])
    assert model.body("lowerback").pos == pytest.approx(old.body("lowerback").pos)  # the spine starts where it did
    assert model.body("lfemur").mass < old.body("lfemur").mass * 1.2  # 0.43 vs 0.383 m: more, not 3x


def test_scale_one_gives_exactly_the_old_model_and_one_factor_is_uniform_scaling():
    base = load_preset("cmu08")
    ones = scale_segments(base, {n: 1.0 for n in base.names})
    assert build_spec(ones).to_xml() == build_spec(base).to_xml()
    assert build_spec(scale_segments(base, {})).to_xml() == build_spec(base).to_xml()
    uniform = scale_segments(base, {n: 0.9 for n in base.names})
    reference = base.scaled(0.9)
    assert np.array_equal(uniform.offsets, reference.offsets)
    assert all(np.array_equal(a.bone_end, b.bone_end) for a, b in zip(uniform.joints, reference.joints, strict=True))


def test_scale_segments_refuses_unknown_bodies_and_bad_factors():
    base = load_preset("cmu08")
    with pytest.raises(KeyError, match="lfemurr"):
        scale_segments(base, {"lfemurr": 1.1})
    with pytest.raises(ValueError, match="> 0"):
        scale_segments(base, {"lfemur": 0.0})
