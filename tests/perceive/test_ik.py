"""IK from HumanEva-15 joints onto cmu08: a pose of cmu08 itself comes back, yaw moves the root only, and
a left/right-swapped joint map cannot fit."""

from __future__ import annotations

import numpy as np
import pytest

from anima.humanoid import load_preset
from anima.motion import Motion
from anima.motion.rotations import quat_from_axis_angle, quat_mul, quat_to_matrix
from anima.perceive.ik import HumanEvaIK, ground_motion, joints_to_motion, set_bone_lengths
from anima.perceive.virtual import CMU_JOINT_MAP

POSE = {"ltibia_x": 0.9, "rtibia_x": 0.3, "lfemur_x": -0.6, "rfemur_x": 0.35, "lfemur_z": -0.15,
        "lradius_x": 1.1, "rradius_x": 0.5, "lhumerus_z": -1.1, "rhumerus_z": 1.0, "lhumerus_x": 0.4}  # fmt: skip
"""A hand-made pose (rad): a stride with bent knees, bent elbows, arms lowered. The spine and the neck stay
straight, so the trunk and the neck have their rest lengths (:meth:`HumanEvaIK.solve`)."""


@pytest.fixture(scope="module")
def skeleton():
    return load_preset("cmu08")


@pytest.fixture(scope="module")
def ik(skeleton):
    return HumanEvaIK(skeleton)


def hand_posed(skeleton, frames: int = 3):
    angles = np.zeros((frames, skeleton.num_dofs))
    for name, value in POSE.items():
        angles[:, skeleton.dof_names.index(name)] = value * np.linspace(1.0, 0.8, frames)
    stand_up = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)  # root frame y up -> world z up
    yaw = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.linspace(0.2, 0.4, frames))
    root_quat = quat_mul(yaw, np.broadcast_to(stand_up, (frames, 4)))
    root_pos = np.array([0.4, -0.3, 0.93]) + np.linspace(0, 0.05, frames)[:, None]
    return root_pos, quat_to_matrix(root_quat), angles


def test_ik_of_cmu08s_own_joints_recovers_the_pose(skeleton, ik):
    root_pos, root_rot, angles = hand_posed(skeleton)
    joints = ik.points_at(root_pos, root_rot, angles)
    np.testing.assert_allclose(set_bone_lengths(joints, ik.bone_lengths), joints, atol=1e-9)  # same proportions
    pos, rot, fitted = ik.solve(joints)
    assert np.abs(ik.points_at(pos, rot, fitted) - joints).max() < 2e-3  # m
    np.testing.assert_allclose(pos, root_pos, atol=5e-3)
    np.testing.assert_allclose(rot, root_rot, atol=0.02)
    for name in ("ltibia_x", "rtibia_x", "lfemur_x", "rfemur_x", "lradius_x", "rradius_x"):  # seen by points
        i = skeleton.dof_names.index(name)
        np.testing.assert_allclose(fitted[:, i], angles[:, i], atol=0.03, err_msg=name)


def test_yaw_rotating_the_input_rotates_the_root_only(skeleton, ik):
    joints = ik.points_at(*hand_posed(skeleton))
    yaw = quat_to_matrix(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(0.7)))
    base = ik.solve(joints)
    turned = ik.solve(joints @ yaw.T)
    np.testing.assert_allclose(turned[0], base[0] @ yaw.T, atol=1e-6)
    np.testing.assert_allclose(turned[1], yaw @ base[1], atol=1e-6)
    np.testing.assert_allclose(turned[2], base[2], atol=1e-6)


def test_a_flipped_joint_map_cannot_fit(skeleton, ik):
    joints = ik.points_at(*hand_posed(skeleton))
    swap = {"l": "r", "r": "l"}
    flipped = {name: swap[cmu[0]] + cmu[1:] for name, cmu in CMU_JOINT_MAP.items() if cmu[0] in swap}
    wrong = HumanEvaIK(skeleton, joint_map=flipped)
    error = np.linalg.norm(wrong.points_at(*wrong.solve(joints)) - joints, axis=-1).mean()
    right = np.linalg.norm(ik.points_at(*ik.solve(joints)) - joints, axis=-1).mean()
    assert right < 1e-3 and error > 0.03  # a mirror image is no rotation: 3 cm off on average at least


def test_ground_motion_puts_the_floor_under_the_feet_and_lifts_dips(skeleton):
    frames = 40
    root = np.tile([0.0, 0.0, 1.2], (frames, 1))
    root[7, 2] -= 0.3  # one frame dips 30 cm: it must not raise the whole clip
    stand_up = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    motion = Motion(skeleton, 30.0, root, np.tile(stand_up, (frames, 1)), np.zeros((frames, skeleton.num_dofs)))
    lowest = ground_motion(motion).global_positions()[..., 2].min(axis=1)
    np.testing.assert_allclose(np.delete(lowest, 7), 0.0, atol=1e-9)
    assert lowest[7] == pytest.approx(0.0, abs=1e-9)


def test_joints_to_motion_is_a_grounded_cmu08_motion(skeleton, ik):
    joints = ik.points_at(*hand_posed(skeleton, frames=4))
    motion = joints_to_motion(joints, 60.0, ik)
    assert motion.fps == 60.0 and motion.skeleton.name == skeleton.name and motion.num_frames == 4
    lowest = motion.global_positions()[..., 2].min(axis=1)
    assert lowest.min() == pytest.approx(0.0, abs=1e-9)  # so the tracker env's own grounding shifts nothing
