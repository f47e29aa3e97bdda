"""The dual loop on the shipped models: seeds, seams from the simulated state, falls, foot geoms, the CLI."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from anima.humanoid import HumanoidConfig, build_spec, load_preset
from anima.synthesize import endless
from anima.synthesize.checkpoints import Predictor, shipped_path
from anima.synthesize.data import FUTURE, PAST
from anima.synthesize.endless import (
    Synthesis,
    clip_qpos,
    floor_clearance,
    foot_geoms,
    foot_tracks,
    start_frames,
    synthesize,
)
from anima.synthesize.features import qpos_features, twist_heading, wrap_angle
from anima.synthesize.physics import qpos_motion
from anima.track.follow import FollowedMotion, follow_motion
from tests.synthesize.test_features import _clip

SEGMENTS = 3


@pytest.fixture(scope="module")
def models():
    from anima.track.runs import load_tracker

    if not shipped_path("mix", "kappa").is_file():
        pytest.skip("no shipped kappa")
    cfg, policy, _ = load_tracker("tracker")
    return Predictor.load(shipped_path("mix", "kappa")), policy, cfg.env_config()


@pytest.fixture(scope="module")
def start() -> np.ndarray:
    clip = _clip(frames=PAST + 1, yaw0=0.0)
    return np.concatenate([clip.root_pos, clip.root_quat, clip.angles], axis=1)


@pytest.fixture(scope="module")
def run(models, start):
    """Seed 0, recording the past that kappa conditioned on for every segment."""
    pasts = []
    original = endless.next_segment

    def recording(predictor, past_qpos, generator=None):
        pasts.append(np.array(past_qpos))
        return original(predictor, past_qpos, generator)

    endless.next_segment = recording
    try:
        result = synthesize(*models, start, SEGMENTS, seed=0)
    finally:
        endless.next_segment = original
    return result, pasts


def test_the_same_seed_gives_the_same_motion_and_another_seed_another(models, start, run):
    result, _ = run
    assert result.sim_qpos.shape == (1 + SEGMENTS * FUTURE, 39) == result.ref_qpos.shape
    np.testing.assert_array_equal(synthesize(*models, start, SEGMENTS, seed=0).sim_qpos, result.sim_qpos)
    other = synthesize(*models, start, SEGMENTS, seed=1)
    assert np.abs(other.sim_qpos[FUTURE:, 7:] - result.sim_qpos[FUTURE:, 7:]).mean() > 0.02


def test_kappa_conditions_on_the_simulated_motion_and_segments_go_on_from_the_simulated_state(models, run):
    result, pasts = run
    np.testing.assert_array_equal(pasts[0][-1], result.sim_qpos[0])
    for k in range(1, SEGMENTS):
        before = result.segments[k - 1]
        if not before.resets:  # the last second as simulated, not as generated
            np.testing.assert_array_equal(pasts[k], before.sim_qpos[-(PAST + 1) :])
            assert np.abs(pasts[k] - before.ref_qpos[-(PAST + 1) :]).max() > 1e-3
        else:  # put back on the reference at its last reset: the reference up to there, then the simulation
            cut = before.resets[-1]
            lived = np.concatenate([before.ref_qpos[: cut + 1], before.sim_qpos[cut + 1 :]])
            np.testing.assert_array_equal(pasts[k], lived[-(PAST + 1) :])
    continued = [k for k in range(1, SEGMENTS) if FUTURE not in result.segments[k - 1].resets]
    assert continued, "every segment ended in a fall: no seam to check"
    _, policy, env_cfg = models
    for k in continued:
        before, segment = result.segments[k - 1], result.segments[k]
        np.testing.assert_array_equal(segment.sim_qpos[0], before.sim_qpos[-1])
        reference = qpos_motion(segment.ref_qpos)
        # the velocity is carried over too: the same reference from a reset onto it moves differently
        carried = follow_motion(policy, env_cfg, reference, initial_state=(before.sim_qpos[-1], before.final_qvel))
        reset = follow_motion(policy, env_cfg, reference)
        np.testing.assert_allclose(carried.sim_qpos[:5], segment.sim_qpos[:5], atol=1e-9)
        assert np.abs(reset.sim_qpos[1] - segment.sim_qpos[1]).max() > 1e-4


def test_falls_are_counted_at_their_frames_and_reset_onto_the_reference(run):
    result, _ = run
    assert result.falls == sum(len(s.resets) for s in result.segments)
    for frame in result.fall_frames:
        np.testing.assert_allclose(result.sim_qpos[frame], result.ref_qpos[frame], atol=1e-9)
    fake = Synthesis(np.zeros((7, 39)), np.zeros((7, 39)), fall_frames=[2, 5])
    assert fake.continuous().tolist() == [True, False, True, True, False, True]
    assert fake.sim_minutes == pytest.approx(6 / 30 / 60)


def test_start_frames_are_seeded_windows_of_the_clip():
    qpos = np.arange(50.0)[:, None] * np.ones((1, 39))
    a, b = start_frames(qpos, 4), start_frames(qpos, 4)
    np.testing.assert_array_equal(a, b)
    assert len(a) == PAST + 1 and np.all(np.diff(a[:, 0]) == 1)
    assert {start_frames(qpos, s)[0, 0] for s in range(20)} != {a[0, 0]}
    with pytest.raises(ValueError, match="31 frames"):
        start_frames(qpos[:30], 0)


def test_foot_tracks_give_the_capsules_lowest_points_as_mujoco_measures_them(start):
    model = build_spec(load_preset("cmu08"), HumanoidConfig(actuators=False)).compile()
    data = mujoco.MjData(model)
    feet = foot_geoms(model)
    assert [model.geom(g).name for g in feet] == ["lfoot_geom", "rfoot_geom"]
    centers, lowest = foot_tracks(start[:3])
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for t in range(3):
        data.qpos[:] = start[t]
        mujoco.mj_kinematics(model, data)
        for i, g in enumerate(feet):
            distance = mujoco.mj_geomDistance(model, data, int(g), floor, 10.0, None)
            assert lowest[t, i] == pytest.approx(distance, abs=1e-6)
            np.testing.assert_allclose(centers[t, i], data.geom_xpos[g])


def test_the_cli_prints_the_summary_and_writes_the_video(tmp_path, capsys):
    from anima.synthesize.commands import main

    if not shipped_path("mix", "kappa").is_file():
        pytest.skip("no shipped kappa")
    out = tmp_path / "walk_on.mp4"
    assert main(["--minutes", "0.03", "--seed", "2", "-o", str(out), "--json", "--width", "64", "--height", "48"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert set(stats) == {"sim_minutes", "segments", "falls", "foot_sliding_mm", "residual_force_n", "rejected"}
    # by default a fall ends its proposal and the loop restarts from the walk with a new one
    assert stats["segments"] == 1 + stats["falls"] and stats["sim_minutes"] == pytest.approx(2 / 60)
    assert out.stat().st_size > 1000
    assert main(["--minutes", "0.03", "--seed", "2", "--recovery", "reference", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["segments"] == 1  # reset onto the reference: one 2 s proposal
    assert main([str(shipped_path("cross", "kappa")), "--minutes", "0.03", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sim_minutes"] == pytest.approx(2 / 60)
    assert main([str(shipped_path("cross", "erd")), "--minutes", "0.03"]) == 1
    assert "kappa" in capsys.readouterr().err


def test_lookahead_throws_away_proposals_the_tracker_falls_on(models, start, monkeypatch):
    """A fake tracker that follows perfectly but 'falls' on its first two tries: the third proposal is kept."""
    predictor, policy, env_cfg = models
    tries = []

    def fake_follow(policy, env_cfg, motion, initial_state=None, stop_at_fall=False):
        q = np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)
        tries.append(q)
        resets = [10] if len(tries) <= 2 else []
        return FollowedMotion(q, np.zeros((len(q), 1, 3)), np.zeros((len(q), 1, 3)), q, resets, 0.0,
                              np.zeros(q.shape[1] - 1))

    monkeypatch.setattr(endless, "follow_motion", fake_follow)
    result = synthesize(predictor, policy, env_cfg, start, segments=1, seed=0, retries=3)
    assert len(tries) == 3 and result.rejected == 2 and result.falls == 0
    assert np.abs(tries[0][1:, 7:] - tries[1][1:, 7:]).max() > 1e-3  # a fresh latent for every try
    np.testing.assert_allclose(result.sim_qpos, tries[2])
    tries.clear()
    result = synthesize(predictor, policy, env_cfg, start, segments=1, seed=0, retries=1)
    assert len(tries) == 2 and result.rejected == 1 and result.fall_frames == [10]  # the last try is kept


@pytest.fixture(scope="module")
def walk() -> np.ndarray:
    """The shipped walk 02_01 (real mocap), the CLI's start and recovery clip."""
    return clip_qpos()


def _lying(q: np.ndarray) -> np.ndarray:
    """``q`` knocked over: on its side (root turned 90 deg about x), root 10 cm up, so it is in the floor."""
    from anima.motion.rotations import quat_mul

    out = q.copy()
    out[2] = 0.1
    out[3:7] = quat_mul(np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]), q[3:7])
    return out


def test_a_fall_restarts_upright_from_real_mocap_where_the_humanoid_fell(models, walk, monkeypatch):
    """A fake tracker follows 20 frames of every proposal, then falls over: after each fall the humanoid
    stands again on a real frame of the walk (not kappa's reference), at the fallen root's place and
    heading, clear of the floor, with the walk's velocity, kappa's next past is the walk's 31 frames there,
    and the loop goes on to the end."""
    predictor, policy, env_cfg = models
    sunk = walk.copy()
    sunk[:, 2] -= 0.15  # every recovery window in the floor: it must be lifted
    starts, pasts = [], []
    original = endless.next_segment

    def recording(predictor, past_qpos, generator=None):
        pasts.append(np.array(past_qpos))
        return original(predictor, past_qpos, generator)

    def falling_follow(policy, env_cfg, motion, initial_state=None, stop_at_fall=False):
        assert stop_at_fall
        q = np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)[:20]
        starts.append(initial_state)
        q[-1] = _lying(q[-1])
        return FollowedMotion(q, np.zeros((20, 1, 3)), np.zeros((20, 1, 3)), q, [20], 1.0, np.zeros(q.shape[1] - 1))

    monkeypatch.setattr(endless, "next_segment", recording)
    monkeypatch.setattr(endless, "follow_motion", falling_follow)
    result = synthesize(predictor, policy, env_cfg, start_frames(walk, 3), SEGMENTS, seed=0, recover_from=sunk)
    assert len(result.sim_qpos) == 1 + SEGMENTS * FUTURE == len(result.ref_qpos)
    assert result.fall_frames == list(range(20, 1 + SEGMENTS * FUTURE, 20))
    assert result.segment_starts == [0, *result.fall_frames[:-1]]  # the last fall is on the last frame
    model = endless._floor_model()
    features = qpos_features(walk, 30)
    for k, frame in enumerate(result.fall_frames):
        state, fallen = result.sim_qpos[frame], result.sim_qpos[frame - 1]
        match = np.flatnonzero(np.abs(walk[:, 7:] - state[7:]).max(axis=1) < 1e-9)
        assert len(match) == 1, "the state after a fall is not a frame of the recovery clip"
        m = int(match[0])
        np.testing.assert_allclose(state[:2], fallen[:2], atol=1e-9)
        assert wrap_angle(twist_heading(state[3:7]) - twist_heading(fallen[3:7])) == pytest.approx(0.0, abs=1e-9)
        assert floor_clearance(model, state) == pytest.approx(0.0, abs=1e-6)  # lifted just clear of the floor
        assert floor_clearance(model, sunk[m]) < -0.05 and state[2] > 0.8  # upright where it lay at 0.1 m
        np.testing.assert_array_equal(result.ref_qpos[frame], state)
        if k + 1 == len(result.fall_frames):  # on the last frame: nothing follows
            break
        # tilt, velocities, yaw rate and hinges of the past are the walk's there (only the height is lifted)
        np.testing.assert_allclose(qpos_features(pasts[k + 1], 30)[:, 1:], features[m - PAST : m, 1:], atol=1e-5)
        np.testing.assert_array_equal(pasts[k + 1][-1], state)
        np.testing.assert_array_equal(starts[k + 1][0], state)
        assert np.abs(starts[k + 1][1]).max() > 0.1  # it goes on with the walk's velocity, not from rest


def test_the_shipped_tracker_recovers_where_resetting_onto_the_reference_cascades(models, walk):
    """Seed 10 falls within 6 s with the shipped tracker: with recovery every fall is followed by a standing,
    floor-clear state that the simulation goes on from; reset onto kappa's reference, it falls again (on this
    machine: 1 fall at 4.6 s with recovery, 3 in the last 1.5 s without)."""
    start = start_frames(walk, 10)
    recovered = synthesize(*models, start, SEGMENTS, seed=10, recover_from=walk)
    plain = synthesize(*models, start, SEGMENTS, seed=10)
    assert recovered.falls >= 1 and plain.falls > recovered.falls
    model = endless._floor_model()
    for frame in recovered.fall_frames:
        state = recovered.sim_qpos[frame]
        assert floor_clearance(model, state) >= -1e-9 and state[2] > 0.8
        if frame + 1 < len(recovered.sim_qpos):  # the next frame is simulated from it: a small step away
            assert 0 < np.abs(recovered.sim_qpos[frame + 1, :3] - state[:3]).max() < 0.1
    for k, begin in enumerate(recovered.segment_starts[1:], 1):  # (the first starts on its grounded reference)
        np.testing.assert_array_equal(recovered.segments[k].sim_qpos[0], recovered.sim_qpos[begin])
