"""The design envs: stages, the method's reward and terminations, MuJoCo failures, fixed designs, gaps,
swimming by thrust, and custom envs."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from anima.design import envs as envs_module
from anima.design.build import gap_edges
from anima.design.envs import ATTRIBUTE, EXECUTION, SKELETON, DesignEnv, env_names, get_spec
from anima.design.graph import ADD_JOINT
from anima.errors import ConfigError


def _fixed(name: str, **kwargs) -> DesignEnv:
    spec = get_spec(name)
    return DesignEnv(name, fixed_design=spec.initial(spec.space).to_dict(), **kwargs)


def _run(env: DesignEnv, controls) -> tuple[float, int, dict]:
    total, steps, info = 0.0, 0, {}
    while True:
        _, r, term, trunc, info = env.step(controls(steps))
        total, steps = total + r, steps + 1
        if term or trunc:
            return total, steps, info


@pytest.mark.parametrize("name", env_names())
def test_stage_switching(name):
    env = DesignEnv(name, max_exec_steps=50)
    obs, _ = env.reset(seed=0)
    for _t in range(5):
        assert obs["stage"] == SKELETON
        assert not obs["sim"].any()
        obs, r, term, trunc, _ = env.step(np.full(len(obs["parent"]), ADD_JOINT))
        assert r == 0.0 and not term and not trunc
    assert obs["stage"] == ATTRIBUTE
    n = len(obs["parent"])
    assert n > get_spec(name).initial(get_spec(name).space).num_nodes  # the skeleton grew
    obs, r, term, trunc, _ = env.step(np.zeros((n, env.spec.space.attr_dim)))
    assert r == 0.0 and obs["stage"] == EXECUTION
    assert obs["sim"][1:].any()
    _, steps, _ = _run(env, lambda t: np.zeros(env.num_controls))
    assert steps <= 50
    obs, _ = env.reset()
    assert obs["stage"] == SKELETON and len(obs["parent"]) == get_spec(name).initial(env.spec.space).num_nodes


def test_episodes_are_1000_steps_unless_configured():
    assert all(get_spec(n).max_exec_steps == 1000 for n in env_names())
    env = _fixed("swimmer", max_exec_steps=5)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.zeros(env.num_controls + 1))
    _, steps, _ = _run(env, lambda t: np.zeros(env.num_controls))
    assert steps == 5


def test_reward_is_forward_velocity_plus_alive_minus_control():
    env = _fixed("locomotion-2d")
    env.reset(seed=0)
    x = env.sim.probe.x(env.sim.data)
    u = np.array([0.5])
    _, r, _, _, info = env.step(u)
    dx = env.sim.probe.x(env.sim.data) - x
    assert info["reward/forward"] == pytest.approx(dx / 0.02)
    assert r == pytest.approx(dx / 0.02 + 1.0 - 1e-4 * 0.25)


@pytest.mark.parametrize("name", ["locomotion-2d", "gap-crosser", "locomotion-3d"])
def test_zero_control_falls_and_ends_early(name):
    """The initial design does not collect the alive bonus by standing still: it topples within 150
    steps (the old env let the biped stand for every step)."""
    env = _fixed(name)
    env.reset(seed=0)
    total, steps, _ = _run(env, lambda t: np.zeros(env.num_controls))
    assert steps < 150
    assert total < 0.1 * env.spec.max_exec_steps * max(env.spec.alive_bonus, 1.0)


def test_height_and_angle_bounds_end_the_episode():
    env = _fixed("locomotion-2d")
    env.reset(seed=0)
    env.sim.data.qpos[2] = math.radians(25)  # root tilted past 20 deg
    _, _, term, _, _ = env.step(np.zeros(env.num_controls))
    assert term
    env.reset(seed=0)
    env.sim.data.qpos[1] = 2.5  # root lifted above 2 m
    _, _, term, _, _ = env.step(np.zeros(env.num_controls))
    assert term


@pytest.mark.parametrize("field,value", [("qvel", 1e12), ("qpos", np.nan)])
def test_mujoco_reset_ends_the_episode_with_zero_reward(field, value):
    """A blow-up that MuJoCo answers by resetting the state is terminal, not a reward spike."""
    env = _fixed("locomotion-2d")
    env.reset(seed=0)
    env.step(np.zeros(env.num_controls))
    getattr(env.sim.data, field)[0] = value
    _, r, term, trunc, info = env.step(np.zeros(env.num_controls))
    assert term and not trunc and r == 0.0
    assert info["sim_unstable"] and info["mujoco_warning"] in ("mjWARN_BADQPOS", "mjWARN_BADQVEL")


def test_fixed_design_model_is_compiled_once(monkeypatch):
    calls = []
    real = envs_module.build_model
    monkeypatch.setattr(envs_module, "build_model", lambda *a, **k: calls.append(1) or real(*a, **k))
    env = _fixed("locomotion-3d", max_exec_steps=3)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        assert obs["stage"] == EXECUTION
        _run(env, lambda t: np.zeros(env.num_controls))
    assert len(calls) == 1
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a["sim"], b["sim"])  # the reset really resets


def test_gaps_are_reachable_crossable_and_falling_in_ends_the_episode():
    world = get_spec("gap-crosser").world
    edges = gap_edges(world)
    first_gap = (edges[0][1], edges[1][0])
    assert first_gap[0] <= 1.0  # reachable: the old first gap at 2 m was never reached
    assert first_gap[1] - first_gap[0] <= 0.3  # narrower than the initial pole is tall (0.4 m leg)
    env = _fixed("gap-crosser")
    env.reset(seed=0)
    env.sim.data.qpos[0] = sum(first_gap) / 2  # the pole stands over the gap
    mujoco.mj_forward(env.sim.model, env.sim.data)
    _, steps, _ = _run(env, lambda t: np.zeros(env.num_controls))
    assert env.sim.probe.height(env.sim.data) < env.spec.min_height and steps < 40


def _undulate(env: DesignEnv, steps: int) -> float:
    env.reset(seed=0)
    com = env.sim.data.subtree_com[1, 0]
    for t in range(steps):
        phase = 2 * np.pi * t * env.spec.control_dt
        env.step(np.array([np.sin(phase), np.sin(phase - 1.2)]))
    return float(env.sim.data.subtree_com[1, 0] - com)


def test_swimmer_moves_by_fluid_thrust_only():
    """An undulating tail moves the centre of mass through the fluid, and not at all without it (an Euler
    integrator would let it 'swim in vacuum')."""
    env = _fixed("swimmer", reset_noise=0.0)
    assert _undulate(env, 300) > 0.3
    vacuum = replace(env.spec.world, density=0.0, viscosity=0.0)
    monkey = _fixed("swimmer", reset_noise=0.0)
    monkey.spec = replace(monkey.spec, world=vacuum)
    monkey._fixed_model = monkey._compile(monkey._fixed)
    assert abs(_undulate(monkey, 300)) < 0.05


CUSTOM = '''
import math
from dataclasses import replace
import mujoco
from anima.design.envs import get_spec

def backwards(spec, s):
    return {"backward": -(s.x_after - s.x_before) / s.dt}

def ramp(spec, world):
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.1], conaffinity=1)
    spec.worldbody.add_geom(name="ramp", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5, 1, 0.05],
                            pos=[2, 0, 0], conaffinity=1)

def make_env():
    return replace(get_spec("locomotion-2d"), name="backwards", reward=backwards, terrain=ramp,
                   max_angle=math.inf, max_exec_steps=20)
'''


def test_custom_env_from_python(tmp_path, monkeypatch):
    (tmp_path / "my_design_env.py").write_text(CUSTOM)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_design_env", raising=False)
    env = _fixed_custom("my_design_env:make_env")
    assert env.sim.model.geom("ramp") is not None
    x = env.sim.probe.x(env.sim.data)
    _, r, _, _, info = env.step(np.array([0.8]))
    assert r == pytest.approx(-(env.sim.probe.x(env.sim.data) - x) / 0.02)
    assert set(info) == {"reward/backward", "x"}
    from anima.cli import main

    assert main(["design", "train", "--env", "my_design_env:make_env", "--out", str(tmp_path / "run"),
                 "--iterations", "1", "--steps-per-iteration", "64", "--num-workers", "1", "--envs-per-worker",
                 "2", "--epochs", "1", "--minibatch-size", "64", "--gnn", "8,8", "--jsmlp", "8",
                 "--value-hidden", "8", "--eval-episodes", "1"]) == 0
    with pytest.raises(ConfigError, match="no_such_module"):
        get_spec("no_such_module:make_env")


def _fixed_custom(name: str) -> DesignEnv:
    spec = get_spec(name)
    env = DesignEnv(name, fixed_design=spec.initial(spec.space).to_dict())
    env.reset(seed=0)
    return env


def test_registry_errors():
    with pytest.raises(ConfigError, match="valid"):
        get_spec("walker")
    with pytest.raises(ConfigError):
        DesignEnv("locomotion-2d", skeleton_steps=-1)
