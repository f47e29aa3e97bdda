"""Model building: every random design compiles and steps, hinge axes never align with their bone, the MJCF
round trip, and the exported body attaches into another model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from anima.design.build import build_model, design_xml
from anima.design.envs import env_names, get_spec
from anima.design.graph import random_design


def test_500_random_designs_compile():
    rng = np.random.default_rng(0)
    sizes = []
    for k in range(500):
        spec = get_spec(env_names()[k % 4])
        start = spec.initial(spec.space) if k % 2 else None
        d = random_design(spec.space, rng, skeleton_steps=int(rng.integers(0, 9)), start=start)
        m = build_model(d, spec.world)
        assert m.nu == d.num_joints * spec.space.hinges_per_joint
        assert m.nbody == d.num_nodes + 1
        sizes.append(d.num_nodes)
    assert max(sizes) >= 18 and min(sizes) <= 3


def test_random_designs_step_without_blowing_up():
    rng = np.random.default_rng(1)
    for name in env_names():
        spec = get_spec(name)
        for _ in range(3):
            d = random_design(spec.space, rng, 5, start=spec.initial(spec.space))
            m = build_model(d, spec.world)
            data = mujoco.MjData(m)
            for _ in range(100):
                data.ctrl[:] = rng.uniform(-1, 1, m.nu)
                mujoco.mj_step(m, data)
            assert np.isfinite(data.qpos).all()


def test_xml_round_trip():
    spec = get_spec("locomotion-3d")
    d = random_design(spec.space, np.random.default_rng(2), 5, start=spec.initial(spec.space))
    m1 = build_model(d, spec.world)
    m2 = mujoco.MjModel.from_xml_string(design_xml(d, spec.world))
    assert (m1.nbody, m1.nu, m1.ngeom) == (m2.nbody, m2.nu, m2.ngeom)
    np.testing.assert_allclose(m1.body_mass, m2.body_mass, rtol=1e-5)
    np.testing.assert_allclose(m1.actuator_gear[:, 0], m2.actuator_gear[:, 0], rtol=1e-5)


def test_design_read_back_from_xml():
    from anima.design.build import design_from_xml
    from anima.errors import MalformedFileError

    for name in env_names():
        spec = get_spec(name)
        d = random_design(spec.space, np.random.default_rng(3), 5, start=spec.initial(spec.space))
        e = design_from_xml(design_xml(d, spec.world), spec.space)
        assert (e.parent, e.slot) == (d.parent, d.slot)
        bones = [np.linalg.norm(spec.space.bone_vector(z)) for z in d.attrs[1:]]
        keep = np.array(bones) > spec.space.min_bone + 1e-6  # shorter bones were stretched on build
        np.testing.assert_allclose(e.attrs[1:][keep], d.attrs[1:][keep], atol=1e-4)
        np.testing.assert_allclose(e.attrs[0, -2], d.attrs[0, -2], atol=1e-4)  # root radius
    try:
        design_from_xml("<mujoco/>", get_spec("swimmer").space)
    except MalformedFileError:
        pass
    else:
        raise AssertionError("an empty model is not a design")


def _capsule_axis(model: mujoco.MjModel, geom: int) -> np.ndarray:
    axis = np.zeros(3)
    mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), model.geom_quat[geom])
    return axis


@pytest.mark.parametrize("name", env_names())
def test_hinge_axes_are_perpendicular_to_their_bone(name):
    """No motor only spins a capsule about its own axis (the old 3D swing about z did, on vertical bones)."""
    spec = get_spec(name)
    rng = np.random.default_rng(4)
    designs = [spec.initial(spec.space)] + [random_design(spec.space, rng, 5, start=spec.initial(spec.space))
                                            for _ in range(20)]
    checked = 0
    for d in designs:
        m = build_model(d, spec.world)
        for j in range(m.njnt):
            if not m.joint(j).name.startswith("j"):
                continue
            body = m.jnt_bodyid[j]
            geom = m.body_geomadr[body]
            cos = abs(float(np.dot(m.jnt_axis[j], _capsule_axis(m, geom))))
            assert cos < 1e-6, (d.codes()[body - 1], m.joint(j).name, cos)
            checked += 1
    assert checked > 50
    if name == "locomotion-3d":  # two independent axes per joint
        m = build_model(designs[0], spec.world)
        assert abs(float(np.dot(m.jnt_axis[1], m.jnt_axis[2]))) < 1e-6


def test_exported_body_attaches_into_another_model_and_is_driven_by_its_controller():
    import torch

    from anima.design.build import body_spec
    from anima.design.envs import BodyProbe, DesignEnv, execution_observation
    from anima.design.policy import ExecutionPolicy, policy_for

    spec = get_spec("locomotion-3d")
    d = random_design(spec.space, np.random.default_rng(5), 5, start=spec.initial(spec.space))
    body = body_spec(d, spec.world, prefix="bot_")
    xml = body.to_xml()
    assert "floor" not in xml and "light" not in xml and "slide" not in xml
    arena = mujoco.MjSpec()
    arena.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1])
    arena.worldbody.add_geom(name="crate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.2], pos=[3, 0, 0.2])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MuJoCo reports the timestep/integrator it keeps from the arena
        arena.attach(mujoco.MjSpec.from_string(xml), prefix="a_", frame=arena.worldbody.add_frame(pos=[1, 0, 0]))
        model = arena.compile()
    assert model.nu == d.num_joints * 2 and model.body("a_bot_n0") is not None
    torch.manual_seed(0)
    controller = policy_for(spec, gnn=(16, 16), jsmlp=(16,), value_hidden=(8,)).control
    controller = ExecutionPolicy.from_compact(controller.compact_state(d.codes().tolist(), half=False))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    probe = BodyProbe(model, d, prefix="a_bot_")
    # the controller sees the same joint features as in its own env
    env = DesignEnv("locomotion-3d", fixed_design=d.to_dict(), reset_noise=0.0)
    own, _ = env.reset(seed=0)
    seen = execution_observation(d, spec, probe, model, data)
    np.testing.assert_allclose(seen["sim"][1:], own["sim"][1:], atol=1e-6)
    np.testing.assert_allclose(seen["sim"][0, :5], own["sim"][0, :5], atol=1e-6)  # height, orientation
    start = data.xpos[probe.root].copy()
    for _ in range(100):
        actions, _ = controller.act([execution_observation(d, spec, probe, model, data)], deterministic=True)
        probe.apply(data, actions[0])
        for _ in range(4):
            mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all() and not any(w.number for w in data.warning)
    assert np.abs(data.ctrl).max() > 0 and np.linalg.norm(data.xpos[probe.root] - start) > 1e-3
