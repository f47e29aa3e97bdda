"""The feature space of the kinematic policy: hand values, invariance to where the clip is, exact inverse."""

from __future__ import annotations

import numpy as np
import pytest

from anima.humanoid import load_preset
from anima.motion.motion import Motion
from anima.motion.rotations import quat_angle, quat_conj, quat_from_axis_angle, quat_mul
from anima.synthesize.features import (
    NUM_ROOT,
    VEL,
    YAW_RATE,
    clip_features,
    features_to_qpos,
    qpos_features,
    start_of,
    turned_to,
    twist_heading,
    wrap_angle,
)

FPS = 30.0


def _clip(frames: int = 40, yaw0: float = 0.3, offset=(0.0, 0.0), seed: int = 0) -> Motion:
    """A curving, tilting walk with a hinge that wraps past pi."""
    skeleton = load_preset("cmu08")
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / FPS
    yaw = yaw0 + 0.8 * t  # turning left at 0.8 rad/s
    speed = 1.2
    step = np.stack([np.cos(yaw[:-1]), np.sin(yaw[:-1])], axis=1) * speed / FPS
    xy = np.concatenate([np.zeros((1, 2)), np.cumsum(step, axis=0)]) + np.asarray(offset)
    pos = np.concatenate([xy, 0.9 + 0.02 * np.sin(6 * t)[:, None]], axis=1)
    tilt = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.1 * np.sin(3 * t))
    quat = quat_mul(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw), tilt)
    angles = 0.3 * rng.standard_normal((frames, skeleton.num_dofs)) * 0.1
    angles[:, 0] = wrap_angle(3.0 + 0.1 * np.arange(frames))  # jumps from ~pi to ~-pi
    return Motion(skeleton, FPS, pos, quat, angles, name="synthetic")


def test_hand_values_of_a_turning_walk():
    feats = clip_features(_clip())
    assert feats.shape == (39, NUM_ROOT + 32)
    # moving along its heading at 1.2 m/s while turning at 0.8 rad/s (the step is taken along the old heading)
    np.testing.assert_allclose(feats[:, VEL.start], 1.2, atol=1e-5)
    np.testing.assert_allclose(feats[:, VEL.start + 1], 0.0, atol=1e-5)
    np.testing.assert_allclose(feats[:, YAW_RATE], 0.8, atol=1e-4)
    np.testing.assert_allclose(feats[:, 0], 0.9 + 0.02 * np.sin(6 * np.arange(1, 40) / FPS), atol=1e-6)


def test_hinge_wrap_is_unwrapped_into_a_continuous_signal():
    angle = clip_features(_clip())[:, NUM_ROOT]
    np.testing.assert_allclose(np.diff(angle), 0.1, atol=1e-5)


def test_features_do_not_depend_on_where_the_clip_starts_or_faces():
    a = clip_features(_clip(yaw0=0.3))
    b = clip_features(_clip(yaw0=2.5, offset=(4.0, -7.0)))
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_a_turned_clip_ends_at_the_given_place_and_heading_with_its_features_unchanged():
    clip = _clip(frames=12, yaw0=0.3)
    qpos = np.concatenate([clip.root_pos, clip.root_quat, clip.angles], axis=1)
    moved = turned_to(qpos, np.array([4.0, -2.0]), 2.5)
    np.testing.assert_allclose(moved[-1, :2], [4.0, -2.0], atol=1e-12)
    assert wrap_angle(twist_heading(moved[-1, 3:7]) - 2.5) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(qpos_features(moved, FPS), qpos_features(qpos, FPS), atol=1e-5)
    np.testing.assert_array_equal(moved[:, 2], qpos[:, 2])  # heights and hinges kept
    np.testing.assert_array_equal(moved[:, 7:], qpos[:, 7:])
    # a rigid turn: the path's length and shape are the same, and it did turn (by 2.5 - 0.3 - 0.8 * 11 / 30)
    np.testing.assert_allclose(np.linalg.norm(np.diff(moved[:, :2], axis=0), axis=1),
                               np.linalg.norm(np.diff(qpos[:, :2], axis=0), axis=1), atol=1e-12)
    assert np.abs(moved[0, :2] - moved[-1, :2] - (qpos[0, :2] - qpos[-1, :2])).max() > 0.05


def test_integration_inverts_the_features_exactly():
    clip = _clip(frames=50, seed=3)
    qpos = features_to_qpos(clip_features(clip), *start_of(clip), FPS)
    np.testing.assert_allclose(qpos[:, :3], clip.root_pos[1:], atol=1e-5)
    assert quat_angle(quat_mul(quat_conj(qpos[:, 3:7]), clip.root_quat[1:])).max() < 1e-5
    np.testing.assert_allclose(wrap_angle(qpos[:, 7:] - clip.angles[1:]), 0.0, atol=1e-5)


def test_integration_starts_from_the_given_root():
    clip = _clip()
    feats = clip_features(clip)
    pos, heading = start_of(clip)
    moved = features_to_qpos(feats, pos + np.array([1.0, 2.0, 0.0]), heading, FPS)
    here = features_to_qpos(feats, pos, heading, FPS)
    np.testing.assert_allclose(moved[:, :2] - here[:, :2], [[1.0, 2.0]] * len(feats), atol=1e-9)
    with pytest.raises(ValueError, match="features"):
        features_to_qpos(feats[:, :NUM_ROOT], pos, heading, FPS)


@pytest.mark.slow
def test_round_trip_on_every_retargeted_clip(data_dir):
    from anima.track.library import load_library

    splits = data_dir / "mocap" / "cmu_amc_large" / "splits"
    library = load_library([str(splits / "train.txt"), str(splits / "test.txt")], fps=FPS)
    worst = 0.0
    for clip in library.motions:
        qpos = features_to_qpos(clip_features(clip), *start_of(clip), FPS)
        rot = quat_angle(quat_mul(quat_conj(qpos[:, 3:7]), clip.root_quat[1:])).max()
        hinge = np.abs(wrap_angle(qpos[:, 7:] - clip.angles[1:])).max()
        worst = max(worst, np.abs(qpos[:, :3] - clip.root_pos[1:]).max(), rot, hinge)
    assert len(library.motions) == 185 and worst < 1e-5, worst
