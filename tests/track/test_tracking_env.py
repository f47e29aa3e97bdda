"""The multi-clip tracking env: worlds track their own clips, the observation is heading-invariant and
depends on the clip, clip ends stay inside their clip, and the learner's sampling weights reach the env."""

import functools

import numpy as np
import pytest

from anima.rl import GaussianMLPPolicy
from anima.rl.rollout import BatchedEnvFn, ParallelSampler, SerialSampler
from anima.sim import frames
from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.track.library import load_library
from anima.track.sampling import HardNegativeSampler

from .conftest import write_short_amc

CFG = ImitationConfig(observation="tracking", phase_obs=False, segment_seconds=0.4)


@pytest.fixture(scope="module")
def motions(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clips")
    write_short_amc(folder / "walk_a.amc", first=0)
    write_short_amc(folder / "walk_b.amc", first=250)
    return load_library([str(folder)], cache_dir=folder / "cache").motions


def _reference_dims(env: ImitationVecEnv) -> int:
    return len(env.future) * len(env.body_ids) * 10  # position, rotation (4) and velocity offsets per body


def test_worlds_track_their_own_clips_and_the_observation_depends_on_the_clip(motions):
    env = ImitationVecEnv(CFG, 2, motions)
    env.reset_one(0, start_frame=3, clip=0)
    env.reset_one(1, start_frame=3, clip=1)
    env.set_state(1, env.physics.qpos[0].copy(), env.physics.qvel[0].copy())  # same body, other clip
    obs = env.observe()
    state = obs.shape[1] - _reference_dims(env)
    assert np.array_equal(obs[0, :state], obs[1, :state])
    assert np.abs(obs[0, state:] - obs[1, state:]).max() > 0.05
    env.reset_one(1, start_frame=3, clip=0)
    assert np.array_equal(env.observe()[0], env.observe()[1])
    assert env.clip.tolist() == [0, 0] and env.ref.num_clips == 2


def test_a_clip_ends_as_terminal_without_reading_the_next_clip(motions):
    env = ImitationVecEnv(CFG, 1, motions)
    last = int(env.ref.clip_frames[0]) - 1
    env.reset_one(0, start_frame=last - 1, clip=0)
    rows, _ = env.ref.index(env.t[:, None] + env.future, env.clip[:, None])
    assert rows.max() == env.ref.clip_start[0] + last  # future frames past the end repeat the last one
    _, _, term, trunc, info = env.step_batch(np.zeros((1, *env.action_space.shape)))
    assert term[0] and not trunc[0] and info["clip_end"][0] == 1.0 and info["track/failed"][0] == 0.0


def _turn(env: ImitationVecEnv, psi: float) -> None:
    """Rotate every reference clip and world 0's simulated state by a yaw ``psi`` about the origin."""
    ref, q = env.ref, np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])
    ref.qpos[:, :3] = frames.rotate_z(ref.qpos[:, :3], psi)
    ref.qpos[:, 3:7] = frames.mul(q, ref.qpos[:, 3:7])
    ref.qvel[:, :3] = frames.rotate_z(ref.qvel[:, :3], psi)
    ref.body_pos[:] = frames.rotate_z(ref.body_pos, psi)
    ref.body_vel[:] = frames.rotate_z(ref.body_vel, psi)
    ref.body_quat[:] = frames.mul(q, ref.body_quat)
    ref.heading[:] = frames.yaw(ref.qpos[:, 3:7])
    qpos, qvel = env.physics.qpos[0].copy(), env.physics.qvel[0].copy()
    qpos[:3], qpos[3:7] = frames.rotate_z(qpos[:3], psi), frames.mul(q, qpos[3:7])
    qvel[:3] = frames.rotate_z(qvel[:3], psi)
    env.set_state(0, qpos, qvel)


def test_a_yaw_rotation_of_sim_and_reference_changes_no_tracking_observation_or_reward(motions):
    plain, turned = ImitationVecEnv(CFG, 1, motions), ImitationVecEnv(CFG, 1, motions)
    for env in (plain, turned):
        env.reset_one(0, start_frame=2, clip=1)
    _turn(turned, 2.1)
    assert np.allclose(plain.observe(), turned.observe(), atol=1e-6)
    rng = np.random.default_rng(1)
    for _ in range(3):
        a = 0.1 * rng.standard_normal((1, *plain.action_space.shape))
        o1, r1, *_ = plain.step_batch(a)
        o2, r2, *_ = turned.step_batch(a)
        assert np.allclose(o1, o2, atol=1e-5) and np.allclose(r1, r2, atol=1e-6)
    assert np.abs(o1).max() > 0.0


def test_hard_negative_weights_move_toward_failing_segments():
    sampler = HardNegativeSampler(np.array([10, 10, 5]), rate=0.5, floor=0.1)
    assert np.allclose(sampler.weights(), [11, 11, 5.5])
    episodes = [{"track/segment": 0, "track/failed": 1.0}, {"track/segment": 1, "track/failed": 0.0},
                {"track/segment": 1, "track/failed": 1.0}]
    sampler.observe(episodes)
    assert sampler.failure.tolist() == [1.0, 0.75, 1.0]  # segment 2 was not seen: unchanged
    for _ in range(20):
        sampler.observe([{"track/segment": 1, "track/failed": 0.0}])
    w = sampler.weights()
    assert w[0] > 9 * w[1]  # the mastered segment is drawn far less often per frame
    again = HardNegativeSampler(np.array([10, 10, 5]), 0.5, 0.1, store=dict(sampler.store))
    assert np.array_equal(again.weights(), w)
    with pytest.raises(ValueError, match="different library"):
        HardNegativeSampler(np.array([10, 10]), 0.5, 0.1, store=dict(sampler.store))


class Recorder:
    def __init__(self, weights):
        self.weights, self.episodes = weights, []

    def env_state(self):
        return {"segment_weights": self.weights}

    def observe(self, episodes):
        self.episodes += episodes


@pytest.mark.parametrize("workers", [1, 2])
def test_the_learner_state_reaches_the_env_and_episodes_report_segment_and_failure(motions, workers):
    env_fn = BatchedEnvFn(functools.partial(ImitationVecEnv, CFG, motions=motions))
    env = env_fn(1)
    policy = GaussianMLPPolicy(env.observation_space.shape[0], env.action_space.shape[0], hidden=(8,),
                               value_hidden=(8,), log_std=0.0)
    if workers == 1:
        sampler = SerialSampler(env_fn, num_envs=3, seed=0)
    else:
        sampler = ParallelSampler(env_fn, policy, num_workers=workers, envs_per_worker=2, seed=0)
    only_clip_1 = (env.segment_clip == 1).astype(float)
    sampler.learner = Recorder(only_clip_1)
    try:
        ro = sampler.collect(policy, iteration=0, horizon=40)
    finally:
        sampler.close()
    episodes = sampler.learner.episodes
    assert len(episodes) == len(ro.episodes) > 0
    assert {int(e["track/clip"]) for e in episodes} == {1}
    assert all(env.segment_clip[int(e["track/segment"])] == 1 for e in episodes)
    assert any(e["track/failed"] == 1.0 for e in episodes)  # a random policy falls
