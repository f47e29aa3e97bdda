"""The imitation env: reference-state init, batched == single, termination, instability, loops."""

import mujoco
import numpy as np
import pytest

from anima.errors import ConfigError
from anima.paths import ASSETS
from anima.sim.imitation import ImitationConfig, ImitationEnv, ImitationVecEnv


@pytest.fixture(scope="module")
def env():
    return ImitationEnv(ImitationConfig())


def test_reset_puts_the_humanoid_on_the_reference(env):
    obs, _ = env.reset(options={"start_frame": 10})
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
    assert np.abs(env.vec.body_positions() - env.vec.reference_positions()).max() < 1e-9
    assert env.action_space.shape == (env.vec.num_hinges + 6,)


def test_zero_residual_action_tracks_then_falls_without_a_policy(env):
    env.reset(options={"start_frame": 0})
    zero = np.zeros(env.action_space.shape, np.float32)
    _, r, term, trunc, info = env.step(zero)
    assert 0.8 < r <= 1.0 and not term  # PD toward the reference pose keeps it close for a step
    assert info["joint_error"] < 0.05
    for _ in range(200):
        _, r, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    assert term and info["joint_error"] > 0.4  # open loop, it falls: the episode ends


def test_batched_env_equals_single_envs():
    cfg = ImitationConfig()
    vec = ImitationVecEnv(cfg, 3)
    singles = [ImitationEnv(cfg) for _ in range(3)]
    starts = [0, 20, 40]
    for i, s in enumerate(starts):
        o_vec = vec.reset_one(i, start_frame=s)
        o_single, _ = singles[i].reset(options={"start_frame": s})
        assert np.allclose(o_vec, o_single)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = (0.05 * rng.standard_normal((3, *vec.action_space.shape))).astype(np.float32)
        obs, rew, _term, _trunc, info = vec.step_batch(a)
        for i, single in enumerate(singles):
            o, r, _te, _tr, inf = single.step(a[i])
            assert np.allclose(obs[i], o, atol=1e-6) and r == pytest.approx(rew[i])
            assert inf["reward/pose"] == pytest.approx(info["reward/pose"][i])


def test_exploding_simulation_ends_the_episode_with_a_flag(env):
    env.reset(options={"start_frame": 0})
    env.data.qvel[:] = 1e6
    obs, r, term, _trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert term and info["sim_unstable"] == 1.0 and np.all(np.isfinite(obs)) and r == 0.0


def test_cyclic_clip_loops_with_root_offset():
    cfg = ImitationConfig(clip=str(ASSETS / "mocap" / "02_01.amc"))
    vec = ImitationVecEnv(cfg, 1)
    ref = vec.ref
    ref.cyclic = True  # treat the walk as a loop to check the bookkeeping
    f, shift = ref.index(np.array([ref.num_frames - 1 + 5]))
    assert f[0] == 5
    expected = ref.qpos[-1, :3] - ref.qpos[0, :3]
    assert np.allclose(shift[0, :2], expected[:2]) and shift[0, 2] == 0.0


def test_modes_and_action_sizes():
    assert ImitationVecEnv(ImitationConfig(rfc="none")).action_space.shape == (32,)
    explicit = ImitationVecEnv(ImitationConfig(rfc="explicit"))
    assert explicit.action_space.shape == (32 + 6 * 3,)  # root and both feet
    _, r, *_ = explicit.step_batch(np.zeros((1, 50)))
    assert np.isfinite(r).all()


def test_stable_pd_option_runs():
    env = ImitationEnv(ImitationConfig(stable_pd=True))
    env.reset(options={"start_frame": 0})
    _, _r, term, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert not term and info["joint_error"] < 0.05
    assert env.model.nu == 0  # torques come from Python, not actuators


def test_bad_config_is_rejected_before_any_work():
    with pytest.raises(ConfigError, match="rfc"):
        ImitationConfig(rfc="sometimes")
    with pytest.raises(ConfigError, match="multiple"):
        ImitationConfig(sim_hz=400, policy_hz=30)
    with pytest.raises(ConfigError, match="clip not found"):
        ImitationConfig(clip="/nonexistent.amc")


def test_a_body_on_the_ground_ends_the_episode_unless_the_reference_puts_it_there(env):
    env.reset(options={"start_frame": 0})
    d = env.data
    d.qpos[2] = 0.1  # lying flat: the torso touches the floor while the reference stands
    d.qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]
    d.qvel[:] = 0.0
    *_, term, _, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert term
    low = env.vec.ref.bone_low
    saved = low.copy()
    low[:] = 0.0  # a reference that lies on the ground itself allows the contact
    try:
        env.reset(options={"start_frame": 0})
        d.qpos[2] = 0.1
        d.qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]
        d.qvel[:] = 0.0
        mujoco.mj_forward(env.model, d)
        assert d.ncon > 0 and not env.vec._bad_contact(d, 1)
    finally:
        low[:] = saved
