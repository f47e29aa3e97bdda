"""MuJoCo Warp backend (``physics: warp``) against MuJoCo C (``mujoco.batch``) on the cmu08 humanoid.

Warp runs its kernels on the CPU here. The first run on a machine compiles them (minutes on a loaded
2-core CPU; Warp caches them in ~/.cache/warp), later runs load them from the cache.

Tolerances. MuJoCo Warp computes in float32, MuJoCo C in float64: from one shared state one substep
differs by ~1e-6 m/s in the joint velocities (float32 rounding of the constraint solve), which contacts
amplify over a second. With elliptic friction cones that is the whole difference: over 1 s (30 policy
steps, 450 substeps, falls included) body positions agree to ~1e-5 m, asserted at 1e-3 m. The humanoid's own
model uses pyramidal cones, whose facets follow each contact's tangent frame, and MuJoCo Warp picks a
different tangent than MuJoCo C for a capsule touching the floor with its end cap (the tibias when
standing): the friction pyramids differ, so the trajectories drift apart by up to ~2 cm over 1 s of PD
tracking (asserted at 5 cm) while the first policy step agrees to ~1e-4 m (asserted at 1e-3 m).
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from anima.errors import ConfigError
from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.sim.physics import BatchPhysics

from .test_device_env import count_host_reads

_skip_without_warp = pytest.mark.skipif(importlib.util.find_spec("mujoco_warp") is None,
                                        reason="mujoco-warp not installed (pip install 'anima[warp]')")


def requires_warp(test):
    """Needs mujoco-warp; marked ``warp``, so it runs with ``pytest -m warp`` (it compiles kernels)."""
    return pytest.mark.warp(_skip_without_warp(test))
SUBSTEPS = ImitationConfig().substeps  # one policy step: 15 substeps at 450 Hz
STARTS = np.array([0, 10, 20, 30])  # reference frames the worlds start at


@pytest.fixture(scope="module")
def env() -> ImitationVecEnv:
    return ImitationVecEnv(ImitationConfig(), 1)


def warp_physics(model: mujoco.MjModel, num_worlds: int, **kw):
    from anima.sim.warp_physics import WarpPhysics

    return WarpPhysics(model, num_worlds, device="cpu", **kw)


def drift(env: ImitationVecEnv, model: mujoco.MjModel, policy_steps: int, noise: float) -> np.ndarray:
    """Largest body-position difference (m) between Warp and C over all worlds, after each of
    ``policy_steps`` steps of PD tracking of the reference (targets: the next reference pose plus Gaussian
    ``noise``, rad) from the reference states at ``STARTS``: [policy_steps]."""
    ref, n = env.ref, len(STARTS)
    c, w = BatchPhysics(model, n), warp_physics(model, n)
    for physics in (c, w):
        physics.set_state(np.arange(n), ref.qpos[STARTS], ref.qvel[STARTS])
    rng = np.random.default_rng(0)
    differences = []
    for k in range(policy_steps):
        targets = ref.qpos[np.minimum(STARTS + k + 1, ref.num_frames - 1), 7:]
        c.ctrl[:] = w.ctrl[:] = targets + noise * rng.normal(size=targets.shape)
        assert not c.step(SUBSTEPS).any() and not w.step(SUBSTEPS).any()
        differences.append(np.linalg.norm(w.xpos - c.xpos, axis=-1).max())
    return np.array(differences)


@requires_warp
@pytest.mark.slow
def test_trajectories_agree_with_elliptic_cones(env):
    model = copy.copy(env.model)
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    assert drift(env, model, policy_steps=30, noise=0.1).max() < 1e-3


@requires_warp
@pytest.mark.slow
def test_trajectories_of_the_env_model(env):
    """The env's own (pyramidal-cone) humanoid: 1 s of PD tracking, bounded by the contact-frame drift."""
    assert env.model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    differences = drift(env, env.model, policy_steps=30, noise=0.0)
    assert differences[0] < 1e-3 and differences.max() < 0.05, differences


def c_forward(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    return data


@requires_warp
def test_derived_arrays_describe_the_state_after_the_step(env):
    w = warp_physics(env.model, 2, velocities=True)
    w.set_state(np.arange(2), env.ref.qpos[STARTS[:2]], env.ref.qvel[STARTS[:2]])
    w.ctrl[:] = env.ref.qpos[STARTS[:2] + 1, 7:]
    w.step(SUBSTEPS)
    for i in range(2):
        expected = c_forward(env.model, w.qpos[i], w.qvel[i])
        for name in ("xpos", "xquat", "xipos", "subtree_com", "cvel", "sensordata"):
            np.testing.assert_allclose(getattr(w, name)[i], getattr(expected, name), atol=2e-4, err_msg=name)
    assert w.sensordata.any()  # the feet are on the floor: the comparison saw contacts


@requires_warp
def test_set_state_resets_only_the_given_worlds(env):
    w = warp_physics(env.model, 3)
    w.set_state(np.arange(3), env.ref.qpos[STARTS[:3]], env.ref.qvel[STARTS[:3]])
    w.ctrl[:] = 0.3
    w.step(SUBSTEPS)
    kept = {name: getattr(w, name)[[0, 2]].copy() for name in ("qpos", "qvel", "ctrl", "xpos")}
    w.set_state(np.array([1]), env.ref.qpos[40], env.ref.qvel[40])
    for name, before in kept.items():
        np.testing.assert_array_equal(getattr(w, name)[[0, 2]], before, err_msg=name)
    np.testing.assert_allclose(w.qpos[1], env.ref.qpos[40], atol=1e-6)
    assert not w.ctrl[1].any() and not w.warp_data.qacc_warmstart.numpy()[1].any()
    np.testing.assert_allclose(w.xpos[1], c_forward(env.model, env.ref.qpos[40], env.ref.qvel[40]).xpos, atol=1e-5)


@requires_warp
def test_blown_up_worlds_are_flagged_and_the_others_go_on(env):
    w = warp_physics(env.model, 2)
    w.set_state(np.arange(2), env.ref.qpos[STARTS[:2]], env.ref.qvel[STARTS[:2]])
    w.qvel[0, 6:] = 1e4  # joints spinning faster than any body moves
    w.refresh(np.array([0]))
    blown = w.step(SUBSTEPS)
    np.testing.assert_array_equal(blown, [True, False])
    c = BatchPhysics(env.model, 1)
    c.set_state(np.array([0]), env.ref.qpos[STARTS[1]], env.ref.qvel[STARTS[1]])
    c.step(SUBSTEPS)
    np.testing.assert_allclose(w.xpos[1], c.xpos[0], atol=1e-3)


@requires_warp
def test_contact_overflow_is_flagged(env, monkeypatch):
    import anima.sim.warp_physics as warp_module

    monkeypatch.setattr(warp_module, "contact_capacity", lambda model: (2, 8))  # standing needs 6 contacts
    w = warp_physics(env.model, 1)
    w.set_state(np.array([0]), env.ref.qpos[0], env.ref.qvel[0])
    assert w.step(1)[0] and w.overflowed()[0]


@requires_warp
def test_torch_arrays_share_the_device_memory(env):
    import torch

    w = warp_physics(env.model, 2, arrays="torch")
    n = warp_physics(env.model, 2)
    for physics in (w, n):
        physics.set_state(np.arange(2), env.ref.qpos[STARTS[:2]], env.ref.qvel[STARTS[:2]])
    assert isinstance(w.qpos, torch.Tensor) and w.qpos.data_ptr() == w.warp_data.qpos.ptr
    w.ctrl[:] = torch.as_tensor(env.ref.qpos[STARTS[:2] + 1, 7:])
    n.ctrl[:] = env.ref.qpos[STARTS[:2] + 1, 7:]
    blown = w.step(SUBSTEPS)
    n.step(SUBSTEPS)
    assert blown.dtype == torch.bool and not blown.any()
    np.testing.assert_array_equal(w.xpos.numpy(), n.xpos)  # same kernels, same inputs: bit-identical


@requires_warp
def test_env_runs_on_warp_like_on_c():
    """``physics: warp`` is the env's device path: torch tensors on Warp's device out of every step, with
    the observations, rewards and terminations of ``physics: c``."""
    import torch

    cfg = ImitationConfig(random_start=False)
    envs = {name: ImitationVecEnv(dataclasses.replace(cfg, physics=name), 2) for name in ("c", "warp")}
    assert envs["warp"].array_device == torch.device("cpu") and envs["c"].array_device is None
    actions = np.random.default_rng(0).normal(0, 0.05, (3, 2, envs["c"].action_space.shape[0]))
    for a in actions:
        obs_c, rew_c, term_c, _, _ = envs["c"].step_batch(a)
        obs_w, rew_w, term_w, _, info_w = envs["warp"].step_batch(torch.as_tensor(a, dtype=torch.float32))
        assert all(isinstance(x, torch.Tensor) for x in (obs_w, rew_w, term_w, *info_w.values()))
        np.testing.assert_allclose(obs_w.numpy(), obs_c, atol=0.05)
        np.testing.assert_allclose(rew_w.numpy(), rew_c, atol=0.02)
        np.testing.assert_array_equal(term_w.numpy(), term_c)


def test_physics_option_is_checked():
    with pytest.raises(ConfigError, match="physics"):
        ImitationConfig(physics="gpu")
    with pytest.raises(ConfigError, match="stable_pd"):
        ImitationConfig(physics="warp", stable_pd=True)


def test_default_physics_does_not_import_warp():
    code = ("import sys; from anima.sim.imitation import ImitationConfig, ImitationVecEnv; "
            "ImitationVecEnv(ImitationConfig(), 1); print(sorted(m for m in sys.modules if 'warp' in m))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@requires_warp
def test_warp_env_steps_and_resets_without_host_copies(monkeypatch):
    """The device path on Warp: every way a tensor's values reach Python or numpy is counted over two
    steps and a reset of some worlds, and none is called."""
    import torch

    env = ImitationVecEnv(ImitationConfig(physics="warp"), 2)
    calls = count_host_reads(monkeypatch)
    actions = torch.zeros((2, *env.action_space.shape))
    for _ in range(2):
        obs, reward, terminated, truncated, _ = env.step_batch(actions)
    env.reset_done(torch.tensor([True, False]), seed=1)
    monkeypatch.undo()
    assert calls == []
    assert all(x.device == env.physics.qpos.device for x in (obs, reward, terminated, truncated))


@requires_warp
def test_a_ppo_iteration_runs_on_warp(tmp_path):
    import functools

    from anima.rl.ppo import PPOConfig, PPOTrainer
    from anima.rl.rollout import BatchedEnvFn

    cfg = PPOConfig(iterations=1, steps_per_iteration=8, num_workers=1, envs_per_worker=2, minibatch_size=8,
                    epochs=1, hidden=(16,), value_hidden=(16,), tensorboard=False)
    env_fn = BatchedEnvFn(functools.partial(ImitationVecEnv, ImitationConfig(physics="warp")))
    result = PPOTrainer(cfg, env_fn, run_dir=tmp_path).train()
    assert result.state.env_steps == 8 and np.isfinite(result.history[0]["losses/policy_loss"])
    assert (tmp_path / "checkpoint.pt").is_file()
