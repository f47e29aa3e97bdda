"""Model building: every random design compiles, steps, and survives an MJCF round trip."""

from __future__ import annotations

import mujoco
import numpy as np

from anima.design.build import build_model, design_xml
from anima.design.envs import env_names, get_spec
from anima.design.graph import random_design


def test_1000_random_designs_compile():
    rng = np.random.default_rng(0)
    sizes = []
    for k in range(1000):
        spec = get_spec(env_names()[k % 4])
        start = spec.initial(spec.space) if k % 2 else None
        d = random_design(spec.space, rng, skeleton_steps=int(rng.integers(0, 9)), start=start)
        m = build_model(d, spec.world)
        assert m.nu == d.num_joints * spec.space.hinges_per_joint
        assert m.nbody == d.num_nodes + 1
        sizes.append(d.num_nodes)
    assert max(sizes) == 20 and min(sizes) <= 3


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
