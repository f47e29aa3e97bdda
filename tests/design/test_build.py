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
