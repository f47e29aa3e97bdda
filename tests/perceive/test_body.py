"""The humanoid fitted to the estimate's bone lengths (``--body uniform|segments``): the lengths read off an
estimate, the fit, and the tracked pipeline on the fitted body."""

from __future__ import annotations

import numpy as np
import pytest

from anima.humanoid import load_preset, scale_segments
from anima.perceive.body import HEIGHT_CHAIN, body_scales, estimate_bone_lengths, fitted_skeleton
from anima.perceive.humaneva import JOINTS, PARENTS
from anima.perceive.ik import HumanEvaIK


@pytest.fixture(scope="module")
def cmu08():
    return load_preset("cmu08")


def _posed(base, scales: dict[str, float]) -> np.ndarray:
    """The 15 points of ``base`` scaled by ``scales`` in a few random poses ``[5, 15, 3]``."""
    ik = HumanEvaIK(scale_segments(base, scales))
    rng = np.random.default_rng(0)
    angles = np.clip(rng.normal(0.0, 0.3, (5, base.num_dofs)), ik.limits[:, 0], ik.limits[:, 1])
    return ik.points_at(rng.normal(0, 1, (5, 3)), np.repeat(np.eye(3)[None], 5, axis=0), angles)


def test_bone_lengths_are_medians_with_left_and_right_averaged():
    joints = np.zeros((3, 15, 3))
    knee, hip = JOINTS.index("lkne"), JOINTS.index("lhip")
    for t, length in enumerate((0.40, 0.44, 0.90)):  # one outlier frame: the median ignores it
        joints[t, knee] = joints[t, hip] + [0.0, 0.0, -length]
    rknee, rhip = JOINTS.index("rkne"), JOINTS.index("rhip")
    joints[:, rknee] = joints[:, rhip] + [0.0, 0.0, -0.36]
    lengths = estimate_bone_lengths(joints)
    assert lengths[knee] == pytest.approx(0.5 * (0.44 + 0.36)) and lengths[rknee] == lengths[knee]
    assert lengths[0] == 0.0 and len(lengths) == len(PARENTS)


def test_segments_recover_the_bone_lengths_of_a_body_of_other_proportions(cmu08):
    # a symmetric body with longer legs, shorter upper arms and a longer trunk than cmu08's
    scales = {"lfemur": 1.12, "rfemur": 1.12 * 0.383 / 0.405, "ltibia": 0.95, "rtibia": 0.95 * 0.404 / 0.406,
              "lhumerus": 0.9, "rhumerus": 0.9 * 0.281 / 0.277, "lowerback": 1.1, "upperback": 1.1, "thorax": 1.1}
    joints = _posed(cmu08, scales)
    wanted = estimate_bone_lengths(joints)
    fitted = HumanEvaIK(fitted_skeleton(cmu08, joints, "segments")).bone_lengths
    limbs = [JOINTS.index(n) for n in ("lkne", "rkne", "lank", "rank", "lelb", "relb", "thorax")]
    np.testing.assert_allclose(fitted[limbs], wanted[limbs], atol=2e-3)
    assert np.abs(HumanEvaIK(cmu08).bone_lengths[limbs] - wanted[limbs]).max() > 0.03  # it did have to move


def test_uniform_is_one_factor_that_matches_the_height(cmu08):
    joints = _posed(cmu08, dict.fromkeys(cmu08.names, 1.07))
    scales = body_scales(cmu08, estimate_bone_lengths(joints), "uniform")
    (factor,) = set(scales.values())
    assert factor == pytest.approx(1.07, abs=5e-3)
    chain = [JOINTS.index(n) for n in HEIGHT_CHAIN]
    fitted = HumanEvaIK(fitted_skeleton(cmu08, joints, "uniform")).bone_lengths
    assert fitted[chain].sum() == pytest.approx(estimate_bone_lengths(joints)[chain].sum(), abs=5e-3)
    assert body_scales(cmu08, estimate_bone_lengths(joints), "cmu08") == {}
    with pytest.raises(ValueError, match="unknown body"):
        body_scales(cmu08, estimate_bone_lengths(joints), "giant")


def test_the_tracker_follows_a_walk_on_a_body_fitted_to_it(cmu08):
    from anima.humanoid import retarget
    from anima.motion import load_motion
    from anima.paths import ASSETS
    from anima.perceive.tracked import load_tracked, track
    from anima.perceive.virtual import cmu_to_humaneva

    smaller = scale_segments(cmu08, dict.fromkeys(cmu08.names, 0.92))
    walk = retarget(load_motion(ASSETS / "mocap" / "02_01.amc"), smaller).resample(30.0).slice(0, 30)

    joints = cmu_to_humaneva(walk)
    seq = track(load_tracked(body="uniform"), joints, 30.0)
    legs = [JOINTS.index(n) for n in ("lkne", "lank", "rkne", "rank")]
    fitted = HumanEvaIK(fitted_skeleton(cmu08, seq.kinematic, "uniform")).bone_lengths[legs]
    # the simulated body is the fitted one (knees and ankles are bone starts: rigid lengths)
    simulated = [np.linalg.norm(seq.sim_joints[:, j] - seq.sim_joints[:, PARENTS[j]], axis=-1) for j in legs]
    np.testing.assert_allclose(np.array(simulated), np.repeat(fitted[:, None], seq.num_frames, axis=1), atol=1e-6)
    wanted = estimate_bone_lengths(joints)[legs]
    assert np.abs(fitted - wanted).max() < 0.5 * np.abs(HumanEvaIK(cmu08).bone_lengths[legs] - wanted).max()
    error = np.linalg.norm(seq.sim_joints - joints, axis=-1).mean()
    assert error < 0.1, error  # m: it tracks the smaller body
    assert seq.sim_feet[..., 2].min(axis=1).mean() < 0.03  # its feet (the fitted model's) on the floor


def test_the_refinement_unit_on_a_fitted_body_poses_that_body(cmu08):
    import torch

    from anima.perceive.refine import RefinementUnit

    unit = RefinementUnit(cmu08, hidden=8, iterations=1)
    scaled = scale_segments(cmu08, {"lfemur": 1.2, "root": 0.6, "lradius": 1.5})
    moved = unit.on_skeleton(scaled)
    assert moved.mlp is unit.mlp  # the same weights, not a copy
    rng = np.random.default_rng(1)
    pose = rng.normal(0, 1, (4, 3)), np.repeat(np.eye(3)[None], 4, axis=0), rng.normal(0, 0.3, (4, cmu08.num_dofs))
    points = moved.fk(*(torch.as_tensor(a) for a in pose)).numpy()
    np.testing.assert_allclose(points, HumanEvaIK(scaled).points_at(*pose), atol=1e-12)
    assert np.abs(points - HumanEvaIK(cmu08).points_at(*pose)).max() > 0.05
