"""BatchPhysics computes the derived arrays of worlds it set (resets) when they are next read, in one
forward call for all of them, and those arrays are what MuJoCo's own forward gives for that state."""

import mujoco
import numpy as np
import pytest

from anima.sim.physics import BatchPhysics

MODEL = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="torso" pos="0 0 1">
      <freejoint/>
      <geom type="capsule" size="0.1 0.3"/>
      <body name="arm" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.05"/>
      </body>
    </body>
  </worldbody>
  <sensor>
    <contact body1="arm" geom2="floor" data="found" reduce="mindist"/>
  </sensor>
</mujoco>
"""


@pytest.fixture
def physics():
    return BatchPhysics(mujoco.MjModel.from_xml_string(MODEL), 3)


def forward_of(model, qpos, qvel):
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    return data


def test_a_reset_world_reads_the_derived_arrays_of_its_new_state(physics, monkeypatch):
    calls = []
    forward = physics.batch.forward
    monkeypatch.setattr(physics.batch, "forward", lambda ids, stage: calls.append(list(ids)) or forward(ids, stage))
    before = physics.xpos.copy()
    qpos = np.array([[0.5, -0.2, 0.12, np.cos(0.4), np.sin(0.4), 0.0, 0.0, 1.1]] * 2)  # arm down to the floor
    physics.set_state(np.array([0, 2]), qpos, np.zeros((2, 7)))
    assert calls == []  # nothing read yet: no forward
    xpos = physics.xpos
    assert calls == [[0, 2]]  # one call for both worlds, when read
    expected = forward_of(physics.model, qpos[0], np.zeros(7))
    for world in (0, 2):
        assert np.array_equal(xpos[world], expected.xpos)
        assert np.array_equal(physics.xquat[world], expected.xquat)
        assert np.array_equal(physics.sensordata[world], expected.sensordata)
    assert np.array_equal(xpos[1], before[1])  # the world not set keeps its arrays
    assert physics.sensordata[0, 0] > 0 and physics.sensordata[1, 0] == 0  # the arm touches only where set
    assert calls == [[0, 2]]  # read again: nothing to compute


def test_a_step_computes_every_world_so_nothing_is_left_to_refresh(physics, monkeypatch):
    physics.set_state(np.array([1]), physics.qpos[1] + 0.01, physics.qvel[1])
    physics.step(2)
    calls = []
    monkeypatch.setattr(physics.batch, "forward", lambda ids, stage: calls.append(ids))
    physics.xpos, physics.data(1)
    assert calls == [] and not physics.stale
