"""Replacing one clip of a reference library in place: the slot's rows become the new clip's, nothing else
changes, and an env on the replaced library behaves as one built on the new clip directly."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from anima.humanoid import load_preset, retarget
from anima.motion import load_motion
from anima.sim.imitation import DEFAULT_CLIP, DEFAULT_SKELETON, ImitationConfig, ImitationVecEnv
from anima.sim.reference import build_reference

FRAMES = 40
PER_FRAME = ("qpos", "qvel", "body_pos", "body_quat", "body_vel", "local_quat", "ee_local", "heading",
             "root_lin_vel", "root_tilt", "bone_low")


@pytest.fixture(scope="module")
def walk():
    """The shipped walk on cmu08 at 30 Hz (the env's own default clip)."""
    source = load_motion(DEFAULT_CLIP, skeleton=DEFAULT_SKELETON)
    return retarget(source, load_preset("cmu08")).resample(30.0)


@pytest.fixture(scope="module")
def clips(walk):
    """Three clips of the walk: slots 0 and 1 of FRAMES frames, slot 2 shorter, and a new clip D of FRAMES
    frames from elsewhere in the walk (a different pose, so its rows differ from every slot's)."""
    a, b, c = walk.slice(0, FRAMES), walk.slice(10, 10 + FRAMES), walk.slice(20, 20 + FRAMES - 7)
    d = replace(walk.slice(30, 30 + FRAMES), name="new")
    return [replace(a, name="a"), replace(b, name="b"), replace(c, name="c")], d


@pytest.fixture(scope="module")
def env_parts():
    env = ImitationVecEnv(ImitationConfig(), 1)
    return env.model, env.body_ids, env.parent_index, env.ee_index


def _reference(motions, parts):
    return build_reference(motions, *parts, fps=30.0)


def test_only_the_slot_is_rewritten_and_equals_the_new_clip_built_alone(clips, env_parts):
    library, d = clips
    ref = _reference(library, env_parts)
    before = {key: getattr(ref, key).copy() for key in PER_FRAME}
    identity = {key: id(getattr(ref, key)) for key in PER_FRAME}
    alone = _reference([d], env_parts)
    ref.replace_clip(1, d)
    rows = slice(int(ref.clip_start[1]), int(ref.clip_start[1] + ref.clip_frames[1]))
    for key in PER_FRAME:
        table = getattr(ref, key)
        assert id(table) == identity[key]  # written in place: views and moved copies stay valid
        np.testing.assert_array_equal(table[rows], getattr(alone, key), err_msg=key)
        outside = np.ones(len(table), dtype=bool)
        outside[rows] = False
        np.testing.assert_array_equal(table[outside], before[key][outside], err_msg=key)
        assert not np.array_equal(before[key][rows], table[rows]), key  # the slot really changed
    assert ref.names == ["a", "new", "c"]
    assert ref.clip_min_root[1] == alone.clip_min_root[0]


def test_a_replaced_library_equals_one_built_on_the_new_clips(clips, env_parts):
    library, d = clips
    ref = _reference(library, env_parts)
    ref.replace_clip(0, d)
    ref.replace_clip(0, library[1])  # twice: nothing of the first replacement may stay behind
    direct = _reference([library[1], library[1], library[2]], env_parts)
    for key in (*PER_FRAME, "clip_start", "clip_frames", "clip_cyclic", "clip_min_root"):
        np.testing.assert_array_equal(getattr(ref, key), getattr(direct, key), err_msg=key)


def test_the_torch_path_writes_on_the_tables_device_and_dtype(clips, env_parts):
    library, d = clips
    like = torch.zeros(1, dtype=torch.float32)
    ref = _reference(library, env_parts).on(like)
    ref.replace_clip(1, d)
    direct = _reference([library[0], d, library[2]], env_parts).on(like)
    for key in (*PER_FRAME, "clip_cyclic", "clip_min_root"):
        table = getattr(ref, key)
        assert isinstance(table, torch.Tensor)
        torch.testing.assert_close(table, getattr(direct, key), rtol=0, atol=0, msg=key)


def test_a_clip_of_another_length_or_slot_is_refused(clips, env_parts):
    library, d = clips
    ref = _reference(library, env_parts)
    with pytest.raises(ValueError, match="holds 40 frames"):
        ref.replace_clip(0, library[2])
    with pytest.raises(IndexError, match="slot 3"):
        ref.replace_clip(3, d)
    with pytest.raises(ValueError, match="builder"):
        replace(ref, builder=None).replace_clip(0, d)


@pytest.mark.parametrize("observation", ["imitation", "tracking"])
def test_the_env_after_replace_behaves_as_an_env_built_on_the_new_clip(clips, observation):
    library, d = clips
    cfg = ImitationConfig(observation=observation, phase_obs=observation == "imitation")
    env = ImitationVecEnv(cfg, 2, motions=library[:2])
    untouched = ImitationVecEnv(cfg, 1, motions=library[:2])
    direct = ImitationVecEnv(cfg, 1, motions=[d])
    sink_before = float(env._sink_height[1])
    env.replace_clip(1, d)
    assert env._sink_height[1] == direct._sink_height[0] != sink_before  # the cached fall height follows
    obs = [env.reset_one(1, start_frame=5, clip=1), env.reset_one(0, start_frame=5, clip=0)]
    expected = [direct.reset_one(0, start_frame=5, clip=0), untouched.reset_one(0, start_frame=5, clip=0)]
    np.testing.assert_array_equal(obs[0], expected[0])
    np.testing.assert_array_equal(obs[1], expected[1])  # the other world's clip is the one it had
    action = np.random.default_rng(0).normal(0.0, 0.1, (2, env.action_space.shape[0])).astype(np.float32)
    for _ in range(FRAMES - 6):  # to the clip's end: the horizon of the new clip is the slot's
        o, r, term, _, info = env.step_batch(action)
        od, rd, termd, _, infod = direct.step_batch(action[1:])
        ou, ru, _, _, _ = untouched.step_batch(action[:1])
        np.testing.assert_array_equal(o[1], od[0])
        np.testing.assert_array_equal(r[1], rd[0])
        np.testing.assert_array_equal(o[0], ou[0])
        np.testing.assert_array_equal(r[0], ru[0])
        assert term[1] == termd[0] and info["clip_end"][1] == infod["clip_end"][0]
        if termd[0]:
            break
