"""``--model tracked``: the humanoid's points and feet from qpos, bone lengths, and the shipped tracker
following a walk given as HumanEva-15 joints."""

from __future__ import annotations

import numpy as np
import pytest

from anima.humanoid import load_preset, motion_to_qpos
from anima.motion import load_motion
from anima.motion.rotations import quat_to_matrix
from anima.paths import ASSETS
from anima.perceive.tracked import foot_points, grounded_soles, load_tracked, qpos_points, track, with_bone_lengths
from anima.perceive.virtual import cmu_to_humaneva

WALK = ASSETS / "mocap" / "02_01.amc"


@pytest.fixture(scope="module")
def tracker():
    return load_tracked()


@pytest.fixture(scope="module")
def walk():
    from anima.humanoid import retarget

    return retarget(load_motion(WALK), load_preset("cmu08")).resample(30.0).slice(0, 45)


def test_qpos_points_read_root_position_quaternion_then_hinges(tracker, walk):
    points = qpos_points(tracker.ik, motion_to_qpos(walk))
    expected = tracker.ik.points_at(walk.root_pos, quat_to_matrix(walk.root_quat), walk.angles)
    np.testing.assert_allclose(points, expected, atol=1e-12)
    limbs = [i for i in range(15) if i not in (0, 1)]  # pelvis and thorax are moved off the CMU joints
    np.testing.assert_allclose(points[:, limbs], cmu_to_humaneva(walk)[:, limbs], atol=1e-9)


def test_foot_points_are_heel_and_toe_below_the_capsule_axis(tracker, walk):
    qpos = motion_to_qpos(walk)[:3]
    feet = foot_points(tracker.model, qpos)
    radius = tracker.model.geom_size[tracker.model.body("lfoot").geomadr[0], 0]
    half = tracker.model.geom_size[tracker.model.body("lfoot").geomadr[0], 1]
    np.testing.assert_allclose(np.linalg.norm(feet[:, 1] - feet[:, 0], axis=-1), 2 * half, atol=1e-9)
    lifted = qpos.copy()
    lifted[:, :3] += [0.5, -0.2, 0.1]  # the feet move with the root, rigidly
    np.testing.assert_allclose(foot_points(tracker.model, lifted) - feet, np.broadcast_to([0.5, -0.2, 0.1], feet.shape),
                               atol=1e-9)
    ankle = walk.global_positions()[:3, walk.skeleton.index("lfoot")]
    ends = feet[:, :2] + [0.0, 0.0, radius]  # the end spheres' centres: one of them is the ankle joint
    np.testing.assert_allclose(np.linalg.norm(ends - ankle[:, None], axis=-1).min(axis=1), 0.0, atol=1e-6)


def test_with_bone_lengths_takes_the_estimates_proportions():
    from scipy.spatial.transform import Rotation

    body = np.random.default_rng(0).normal(size=(15, 3))
    joints = np.einsum("tij,kj->tki", Rotation.random(5, random_state=1).as_matrix(), body)  # rigid: fixed bones
    np.testing.assert_allclose(with_bone_lengths(joints, joints), joints, atol=1e-9)
    bigger = with_bone_lengths(joints, 1.5 * joints)  # every bone 1.5 times longer, directions kept
    np.testing.assert_allclose(bigger - bigger[:, :1], 1.5 * (joints - joints[:, :1]), atol=1e-9)


def test_grounded_soles_puts_the_low_percentile_of_the_lowest_point_on_the_floor():
    feet = np.zeros((100, 4, 3))
    feet[..., 2] = np.linspace(-0.04, 0.2, 4) + np.linspace(0, 0.1, 100)[:, None]
    shifted = grounded_soles(feet)
    assert np.percentile(shifted[..., 2].min(axis=1), 5) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(shifted[..., 2], axis=0), np.diff(feet[..., 2], axis=0))


def test_the_shipped_tracker_follows_a_walk_given_as_humaneva_joints(tracker, walk):
    seq = track(tracker, cmu_to_humaneva(walk), 30.0)
    assert seq.num_frames == walk.num_frames and seq.sim_feet.shape == (walk.num_frames, 4, 3)
    error = np.linalg.norm(seq.sim_joints - seq.ref_joints, axis=-1).mean()
    assert error < 0.1, error  # m: it tracks the reference it was given
    assert seq.sim_feet[..., 2].min(axis=1).mean() < 0.03  # standing on the floor, not floating
    assert not np.allclose(seq.sim_joints, seq.ref_joints, atol=1e-3)  # simulated, not copied


def test_evaluate_tracked_reports_every_row_resets_and_speed(tracker, humaneva_folder):
    import torch

    from anima.perceive.evaluate import sole_offset_m
    from anima.perceive.humaneva import load_humaneva
    from anima.perceive.lifter import CausalLifter, LifterArch
    from anima.perceive.tracked import ROWS, evaluate_tracked

    from .conftest import synthetic_cameras

    data = load_humaneva(humaneva_folder)
    cams = {f"S{s}/C{c + 1}": cam for s in (1, 2, 3) for c, cam in enumerate(synthetic_cameras())}
    torch.manual_seed(0)
    lifter = CausalLifter(LifterArch((3,), channels=8, dropout=0.0))
    res = evaluate_tracked(lifter, tracker, data.test[:1], cams, "clean", sole_offset_m(data.all_train_takes()))
    assert set(res["rows"]) == set(ROWS) - {"refined", "refined_bones"}  # those need --refine
    assert res["mpjpe"] == res["rows"]["tracked"]["mpjpe"]
    assert res["sequences"] == 3 and res["frames"] == 3 * 60  # 120 frames at 60 Hz -> 60 at 30 Hz, 3 cameras
    assert res["fps"] > res["fps_pipeline"] > 0 and res["resets"] >= 0
    kin, ref = res["rows"]["kinematic"], res["rows"]["reference"]
    assert kin["mpjpe"] != ref["mpjpe"] and kin["gt_fs"] == ref["gt_fs"]  # one ground truth, different rows


def test_a_single_frame_stands_on_the_reference(tracker, walk):
    seq = track(tracker, cmu_to_humaneva(walk)[:2], 60.0)  # 2 frames at 60 Hz: 1 at the tracker's 30 Hz
    assert seq.num_frames == 1 and seq.resets == []
    np.testing.assert_allclose(seq.sim_joints, seq.ref_joints)


def test_smoothing_keeps_a_still_pose_and_looks_ahead_at_most_four_sigmas():
    from anima.perceive.tracked import MAX_SMOOTHING_S, smooth

    still = np.tile(np.arange(45.0).reshape(15, 3), (30, 1, 1))
    np.testing.assert_allclose(smooth(still, 0.1, 30.0), still)
    assert smooth(still, 0.0, 30.0) is still
    impulse = np.zeros((60, 15, 3))
    impulse[40] = 1.0
    seen = np.flatnonzero(np.abs(smooth(impulse, MAX_SMOOTHING_S, 30.0)).sum((1, 2)) > 0)
    assert seen.min() == 40 - round(4 * MAX_SMOOTHING_S * 30.0)  # 15 frames = the tracker's own 0.5 s lag
    with pytest.raises(ValueError, match="smoothing_s"):
        load_tracked(smoothing_s=0.5)
