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
    env.qvel[:] = 1e6  # state rows are live: the next step starts from this
    obs, r, term, _trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert term and info["sim_unstable"] == 1.0 and np.all(np.isfinite(obs)) and r == 0.0


def test_a_mujoco_reset_after_bad_accelerations_is_caught(env):
    env.reset(options={"start_frame": 0})
    env.qpos[7:] = 1e12  # beyond mjMAXVAL: MuJoCo warns and resets the world to qpos0
    *_, term, _trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert term and info["sim_unstable"] == 1.0


def test_every_mujoco_reset_is_caught_also_after_the_env_reset_the_world():
    env = ImitationEnv(ImitationConfig())  # its own world: no earlier test's warnings
    for _ in range(2):  # MuJoCo sets its warning count to 1 at each of its resets: the env must clear it
        env.reset(options={"start_frame": 0})
        env.qpos[7:] = 1e12
        *_, term, _trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert term and info["sim_unstable"] == 1.0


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


def _lying_flat(env):
    qpos, qvel = env.qpos.copy(), np.zeros(env.model.nv)
    qpos[2] = 0.1  # the torso on the floor while the reference stands
    qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]
    env.vec.set_state(0, qpos, qvel)


def test_a_body_on_the_ground_ends_the_episode_unless_the_reference_puts_it_there(env):
    env.reset(options={"start_frame": 0})
    _lying_flat(env)
    assert env.vec._fallen()[0]
    low = env.vec.ref.bone_low
    saved = low.copy()
    low[:] = 0.0  # a reference that lies on the ground itself allows the contact
    try:
        assert not env.vec._fallen()[0]
    finally:
        low[:] = saved
    env.reset(options={"start_frame": 0})  # standing on the feet is no fall
    assert not env.vec._fallen()[0]


def _yaw_quat(psi: float) -> np.ndarray:
    return np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])


def _rotate_world(vec: ImitationVecEnv, psi: float) -> None:
    """Rotate the reference and the simulated state of world 0 by a yaw ``psi`` about the origin."""
    from anima.sim import frames

    ref, q = vec.ref, _yaw_quat(psi)
    ref.qpos[:, :3] = frames.rotate_z(ref.qpos[:, :3], psi)
    ref.qpos[:, 3:7] = frames.mul(q, ref.qpos[:, 3:7])
    ref.qvel[:, :3] = frames.rotate_z(ref.qvel[:, :3], psi)  # free-joint linear velocity is world-frame
    ref.body_pos[:] = frames.rotate_z(ref.body_pos, psi)
    ref.heading[:] = frames.yaw(ref.qpos[:, 3:7])
    qpos, qvel = vec.physics.qpos[0].copy(), vec.physics.qvel[0].copy()
    qpos[:3], qpos[3:7] = frames.rotate_z(qpos[:3], psi), frames.mul(q, qpos[3:7])
    qvel[:3] = frames.rotate_z(qvel[:3], psi)
    vec.set_state(0, qpos, qvel)


@pytest.mark.parametrize("rfc", ["implicit", "explicit"])
def test_a_yaw_rotation_of_sim_and_reference_changes_no_observation_or_reward(rfc):
    cfg = ImitationConfig(rfc=rfc)
    plain, turned = ImitationVecEnv(cfg, 1), ImitationVecEnv(cfg, 1)
    plain.reset_one(0, start_frame=12)
    turned.reset_one(0, start_frame=12)
    _rotate_world(turned, 2.1)
    assert np.allclose(plain.observe(), turned.observe(), atol=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(3):
        a = 0.1 * rng.standard_normal((1, *plain.action_space.shape))
        o1, r1, *_, info1 = plain.step_batch(a)
        o2, r2, *_, info2 = turned.step_batch(a)
        assert np.allclose(o1, o2, atol=1e-5) and np.allclose(r1, r2, atol=1e-6)
        assert info1["joint_error"] == pytest.approx(info2["joint_error"], abs=1e-6)


def test_heading_and_root_offset_are_observed_so_drift_can_be_corrected():
    vec = ImitationVecEnv(ImitationConfig(), 1)
    vec.reset_one(0, start_frame=5)
    before = vec.observe()[0]
    qpos = vec.physics.qpos[0].copy()
    qpos[0] += 0.3  # the simulated root drifted 0.3 m along world x, heading unchanged
    vec.set_state(0, qpos, vec.physics.qvel[0].copy())
    moved = vec.observe()[0]
    changed = np.flatnonzero(~np.isclose(before, moved))
    assert len(changed) >= 2  # the root offset to the reference (heading frame, x and y)
    assert np.linalg.norm(moved[changed] - before[changed]) == pytest.approx(0.3, abs=1e-6)
    qpos[3:7] = frames_mul_yaw(qpos[3:7], 0.5)  # now turned 0.5 rad away from the reference heading
    vec.set_state(0, qpos, vec.physics.qvel[0].copy())
    sin_cos = slice(-4, -2)  # (sin, cos) of the reference heading minus the simulated one, before the phase
    start = np.arctan2(*before[sin_cos])  # the next reference frame turns a little on its own
    assert np.allclose(vec.observe()[0][sin_cos], [np.sin(start - 0.5), np.cos(start - 0.5)], atol=1e-6)


def frames_mul_yaw(quat: np.ndarray, psi: float) -> np.ndarray:
    from anima.sim import frames

    return frames.mul(_yaw_quat(psi), quat)


def test_the_global_root_position_is_rewarded():
    vec = ImitationVecEnv(ImitationConfig(), 2)
    for i in range(2):
        vec.reset_one(i, start_frame=5)
    qpos = vec.physics.qpos[1].copy()
    qpos[:2] += 0.5  # world 1 is displaced, same pose
    vec.set_state(1, qpos, vec.physics.qvel[1].copy())
    _, reward, *_, info = vec.step_batch(np.zeros((2, *vec.action_space.shape)))
    assert info["reward/root_pos"][0] > 0.99 and info["reward/root_pos"][1] < np.exp(-10 * 0.5 * 0.9)
    assert info["reward/pose"][1] == pytest.approx(info["reward/pose"][0], abs=0.02)
    assert reward[1] < reward[0]


def test_a_non_cyclic_clip_ends_as_terminal_at_its_last_frame():
    vec = ImitationVecEnv(ImitationConfig(), 1)
    last = vec.ref.num_frames - 1
    vec.reset_one(0, start_frame=last - 2)
    zero = np.zeros((1, *vec.action_space.shape))
    _, _, term, trunc, info = vec.step_batch(zero)
    assert not term[0] and not trunc[0]
    _, _, term, trunc, info = vec.step_batch(zero)
    assert vec.t[0] == last and term[0] and not trunc[0] and info["clip_end"][0] == 1.0


def test_a_cyclic_episode_runs_across_the_wrap_without_a_jump():
    vec = ImitationVecEnv(ImitationConfig(episode_steps=20), 1)
    vec.ref.cyclic = True  # the walk treated as a loop: the episode crosses frame T-1 -> 0 (+ one cycle)
    period = vec.ref.num_frames - 1
    vec.reset_one(0, start_frame=period - 4)
    zero = np.zeros((1, *vec.action_space.shape))
    refs, errs = [vec.reference_positions()[0]], []
    for _ in range(8):
        _, _, term, trunc, info = vec.step_batch(zero)
        assert not term[0] and not trunc[0]
        refs.append(vec.reference_positions()[0])
        errs.append(info["joint_error"][0])
    assert vec.t[0] > period
    steps = np.linalg.norm(np.diff(np.array(refs), axis=0), axis=1)
    assert steps.max() < 0.1  # the root keeps walking forward: no jump back to the clip's start
    assert max(errs) < 0.2


def test_explicit_residual_constants_follow_the_thesis_code():
    vec = ImitationVecEnv(ImitationConfig(rfc="explicit"), 1)
    vec.reset_one(0, start_frame=5)
    action = np.zeros((1, *vec.action_space.shape))
    action[0, vec.num_hinges + 3:vec.num_hinges + 6] = [0.1, 0.0, 0.2]  # the root's force, normalized
    action[0, vec.num_hinges:vec.num_hinges + 3] = [0.3, 0.0, 0.0]  # its contact point
    *_, info = vec.step_batch(action)
    assert info["reward/residual"][0] == pytest.approx(np.exp(-20 * 0.05))  # k_vf 20 on the forces
    assert info["reward/contact_point"][0] == pytest.approx(np.exp(-10 * 0.09))  # k_cp 10
    assert vec.weights["residual"] == 0.1 and vec.weights["contact_point"] == 0.1


@pytest.mark.parametrize("stable_pd", [False, True])
def test_an_explicit_root_force_accelerates_the_center_of_mass_by_f_over_m(stable_pd):
    """In the air (no contacts), the only external force besides gravity is the residual one: the
    difference between two worlds with and without it is Δv = F T / m, whatever PD does inside."""
    vecs = [ImitationVecEnv(ImitationConfig(rfc="explicit", stable_pd=stable_pd), 1) for _ in range(2)]
    action = np.zeros((2, *vecs[0].action_space.shape))
    action[1, vecs[0].num_hinges + 5] = 1.0  # world 1: +100 N along the root's z axis
    com_vel = []
    for k, vec in enumerate(vecs):
        vec.reset_one(0, start_frame=5)
        qpos = vec.physics.qpos[0].copy()
        qpos[2] += 3.0
        qpos[3:7] = [1.0, 0.0, 0.0, 0.0]  # upright root: its z axis is world z
        vec.set_state(0, qpos, np.zeros(vec.model.nv))
        vec.step_batch(action[k:k + 1])
        data = vec.physics.data(0)
        mujoco.mj_forward(vec.model, data)
        com_vel.append(_com_velocity(vec.model, data))
    mass = vecs[0].model.body_subtreemass[0]
    dv = com_vel[1] - com_vel[0]
    assert dv[2] == pytest.approx(100.0 / mass / 30.0, rel=0.02)
    assert abs(dv[0]) < 0.05 * dv[2] and abs(dv[1]) < 0.05 * dv[2]


def _com_velocity(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Linear velocity of the whole body's center of mass (mass-weighted body velocities)."""
    total = np.zeros(3)
    for body in range(1, model.nbody):
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
        total += model.body_mass[body] * vel[3:]
    return total / model.body_subtreemass[0]


def test_explicit_forces_are_world_wrenches_at_the_center_of_mass_of_the_moving_body():
    """The force (body frame in the action) is applied in world coordinates at the body's center of mass,
    with the torque of its offset contact point: MuJoCo then moves it with the body every substep."""
    from anima.sim import frames

    vec = ImitationVecEnv(ImitationConfig(rfc="explicit"), 1)
    vec.reset_one(0, start_frame=20)
    action = np.zeros((1, *vec.action_space.shape))
    point, force = np.array([0.5, -0.2, 0.1]), np.array([0.3, 0.6, -0.2])
    action[0, vec.num_hinges:vec.num_hinges + 6] = np.concatenate([point, force])  # the root's (point, force)
    phys, root = vec.physics, vec.explicit_ids[0]
    quat, pos, com = phys.xquat[0, root].copy(), phys.xpos[0, root].copy(), phys.xipos[0, root].copy()
    vec.step_batch(action)
    world_force = frames.rotate(quat, force * 100.0)
    world_point = pos + frames.rotate(quat, point * 0.2)
    assert np.allclose(phys.xfrc_applied[0, root, :3], world_force)
    assert np.allclose(phys.xfrc_applied[0, root, 3:], np.cross(world_point - com, world_force))


def test_reset_many_is_reset_one_for_each_world_in_one_computation():
    """The rollout runner's batched resets: the same random starts (each world's own generator), states
    and observations, bit for bit, as a reset_one per world; and each world gets its own start."""
    one, many = ImitationVecEnv(ImitationConfig(), 4), ImitationVecEnv(ImitationConfig(), 4)
    worlds = np.array([0, 2, 3])
    expected = np.array([one.reset_one(int(i)) for i in worlds])
    obs = many.reset_many(worlds)
    assert obs.dtype == np.float32 and np.array_equal(obs, expected)
    for name in ("t", "clip", "segment", "episode_start"):
        assert np.array_equal(getattr(many, name), getattr(one, name)), name
    assert np.array_equal(many.physics.qpos, one.physics.qpos) and np.array_equal(many.physics.xpos, one.physics.xpos)
    assert len(set(many.t[worlds].tolist())) == 3  # three different random starts, three observations
    assert not np.array_equal(obs[0], obs[1])
    assert many.reset_many(np.array([], dtype=np.int64)).shape == (0, *many.observation_space.shape)


@pytest.mark.parametrize("w_vel", [0.0, 0.2])
def test_the_imitation_mean_is_over_the_tracking_terms_whatever_their_order(w_vel):
    """With no joint velocity term the imitation terms lead the reward's and the imitation mean is read off
    its partial sums; with one (second in the imitation order, sixth in the reward's) it is summed apart."""
    from anima.sim.rewards import IMITATION_TERMS, RewardConfig, combine

    env = ImitationVecEnv(ImitationConfig(reward=RewardConfig(w_vel=w_vel)), 2)
    _, reward, _, _, info = env.step_batch(np.zeros((2, *env.action_space.shape), np.float32))
    terms = {name: info[f"reward/{name}"] for name in IMITATION_TERMS if f"reward/{name}" in info}
    assert ("vel" in terms) == (w_vel > 0)
    assert np.allclose(info["reward/imitation"], combine(terms, env.weights), rtol=1e-15)
    assert not np.allclose(info["reward/imitation"], reward)  # the reward has the residual term too
