"""The refinement unit's pretraining (cached samples, an identity start, exact resume) and the shipped unit:
it moves a perturbed pose towards the truth, reads the keypoints, and adds its rows to the tracked evaluation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from anima.humanoid import load_preset
from anima.metrics.pose import mpjpe_mm
from anima.perceive import refine_train
from anima.perceive.config import RefineConfig
from anima.perceive.humaneva import load_humaneva
from anima.perceive.ik import HumanEvaIK
from anima.perceive.lifter import CausalLifter, LifterArch
from anima.perceive.models import SHIPPED_REFINER
from anima.perceive.refine import Evidence, refine_sequence
from anima.perceive.refine_train import load_data, train_refiner

from .conftest import synthetic_cameras

TINY = RefineConfig(max_steps=4, steps_per_round=2, batch_size=8, hidden=8, iterations=2, noisy_draws=1,
                    synthetic_fraction=0.5)
shipped = pytest.mark.skipif(not SHIPPED_REFINER.is_file(), reason="no shipped refinement unit")


def _cameras() -> dict:
    return {f"S{s}/C{c + 1}": cam for s in (1, 2, 3) for c, cam in enumerate(synthetic_cameras())}


@pytest.fixture(scope="module")
def skeleton():
    return load_preset("cmu08")


@pytest.fixture
def tiny_data(humaneva_folder, tmp_path):
    torch.manual_seed(0)
    kinpose = CausalLifter(LifterArch((3, 3), channels=8, dropout=0.0)).eval()
    data = load_humaneva(humaneva_folder)
    args = (kinpose, data.train[:1], data.val[:1], _cameras(), TINY, 30.0)
    return args, load_data(*args, cache=tmp_path / "frames.npz"), tmp_path / "frames.npz"


def test_samples_are_cached_under_a_key_of_their_inputs(tiny_data, monkeypatch):
    args, built, cache = tiny_data
    kinpose, train, val, cameras, cfg, rate = args
    for frames, takes in ((built.train, train), (built.val, val)):  # both 30 Hz phases, 3 cameras, 2 variants
        assert len(frames) == sum(t.num_frames for t in takes) * 3 * 2
    monkeypatch.setattr(refine_train, "build_frames", lambda *a: pytest.fail("rebuilt despite a matching cache"))
    again = load_data(*args, cache=cache)
    for field in refine_train.FIELDS:
        np.testing.assert_array_equal(getattr(again.train, field), getattr(built.train, field), err_msg=field)
    key = refine_train.cache_key(*args)
    assert refine_train.cache_key(kinpose, train, val, cameras, dataclasses.replace(cfg, noisy_draws=2), rate) != key
    with torch.no_grad():
        next(kinpose.parameters()).add_(1.0)  # another KinPose: another key
    assert refine_train.cache_key(*args) != key


def test_training_starts_from_the_unrefined_pose_and_resumes_exactly(tiny_data, tmp_path):
    _, data, _ = tiny_data
    straight = train_refiner(TINY, data, tmp_path / "straight")
    unrefined = mpjpe_mm(HumanEvaIK(load_preset("cmu08")).points_at(data.val.root_pos, data.val.root_rot,
                                                                      data.val.angles), data.val.gt)
    assert straight["val_unrefined_mm"] == pytest.approx(unrefined, rel=1e-9)  # the identity unit
    train_refiner(dataclasses.replace(TINY, max_steps=2), data, tmp_path / "resumed")
    resumed = train_refiner(TINY, data, tmp_path / "resumed", resume=True)
    assert straight["step"] == resumed["step"] == 4
    for key, value in straight["state"].items():
        torch.testing.assert_close(resumed["state"][key], value, rtol=0, atol=0, msg=key)
    assert resumed["best_val"] == straight["best_val"]
    assert not torch.equal(straight["state"]["mlp.4.weight"], torch.zeros_like(straight["state"]["mlp.4.weight"]))


def _exact_evidence(skeleton, root_pos, root_rot, angles) -> Evidence:
    cam = synthetic_cameras()[0]
    points = HumanEvaIK(skeleton).points_at(root_pos, root_rot, angles)
    c = cam.to_camera(points)
    return Evidence(c[..., :2] / c[..., 2:3], np.ones(points.shape[:2]), cam.R, cam.t)


def _walk_poses(skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three frames of the shipped CMU walk on ``cmu08``, 4 m in front of the first synthetic camera."""
    from anima.humanoid import retarget
    from anima.motion import load_motion
    from anima.motion.rotations import quat_to_matrix
    from anima.paths import ASSETS

    walk = retarget(load_motion(ASSETS / "mocap" / "02_01.amc"), skeleton).resample(30.0).slice(0, 30)
    root_pos = walk.root_pos[::10] - walk.root_pos[::10].mean(0) + [0.3, 0.0, walk.root_pos[:, 2].mean()]
    return root_pos, quat_to_matrix(walk.root_quat[::10]), walk.angles[::10]


@shipped
def test_the_shipped_unit_moves_a_perturbed_pose_towards_the_truth(skeleton):
    """Four hinges and the root off at once (68 mm): the shipped unit brings the pose back towards its own
    exact keypoints (to 51 mm). It is not a general corrector: trained on real frames only, it makes a
    single small perturbation worse (docs/results/perceive.md, part 3)."""
    from anima.perceive.models import refiner

    unit, ik = refiner(), HumanEvaIK(skeleton)
    root_pos, root_rot, angles = _walk_poses(skeleton)
    evidence = _exact_evidence(skeleton, root_pos, root_rot, angles)  # the truth's own keypoints
    truth = ik.points_at(root_pos, root_rot, angles)
    perturbed = angles.copy()
    for name, delta in (("ltibia_x", 0.3), ("rfemur_x", -0.25), ("lradius_x", 0.3), ("rhumerus_z", 0.25)):
        perturbed[:, skeleton.dof_names.index(name)] += delta
    moved = root_pos + np.array([0.04, 0.0, -0.03])
    before = np.linalg.norm(ik.points_at(moved, root_rot, perturbed) - truth, axis=-1).mean()
    pos, refined = refine_sequence(unit, moved, root_rot, perturbed, evidence, ik.limits)
    after = np.linalg.norm(ik.points_at(pos, root_rot, refined) - truth, axis=-1).mean()
    assert after < 0.8 * before, (before, after)


@shipped
def test_the_shipped_unit_reads_the_keypoints(skeleton):
    from anima.perceive.models import refiner

    unit, ik = refiner(), HumanEvaIK(skeleton)
    root_pos, root_rot, angles = _walk_poses(skeleton)
    evidence = _exact_evidence(skeleton, root_pos, root_rot, angles)
    refined = refine_sequence(unit, root_pos, root_rot, angles, evidence, ik.limits)[1]
    observed = evidence.observed.copy()
    observed[:, 4] += [0.03, -0.02]  # the left wrist seen elsewhere
    moved = dataclasses.replace(evidence, observed=observed)
    assert np.abs(refine_sequence(unit, root_pos, root_rot, angles, moved, ik.limits)[1] - refined).max() > 1e-3
    unseen = np.where(np.arange(15) == 4, 0.0, evidence.confidence)  # ... with confidence 0: it does not pull
    a, b = (refine_sequence(unit, root_pos, root_rot, angles, dataclasses.replace(e, confidence=unseen), ik.limits)[1]
            for e in (moved, evidence))
    np.testing.assert_allclose(a, b, atol=1e-12)


@shipped
def test_the_tracked_evaluation_adds_the_refined_rows(humaneva_folder):
    from anima.perceive.models import kinpose, refiner
    from anima.perceive.tracked import evaluate_tracked, load_tracked

    takes = load_humaneva(humaneva_folder).test[:1]
    lifter = kinpose()
    plain = evaluate_tracked(lifter.model, load_tracked(), takes, _cameras(), "clean", lifter.sole_offset_m)
    refined = evaluate_tracked(lifter.model, load_tracked(refiner=refiner()), takes, _cameras(), "clean",
                               lifter.sole_offset_m)
    assert "refined" not in plain["rows"] and {"refined", "refined_bones"} <= set(refined["rows"])
    for row in ("reference", "smoothed", "kinematic"):  # the unrefined rows do not change
        assert refined["rows"][row]["mpjpe"] == pytest.approx(plain["rows"][row]["mpjpe"], rel=1e-9)
    assert refined["rows"]["refined"]["mpjpe"] != pytest.approx(refined["rows"]["reference"]["mpjpe"], rel=1e-3)
    assert refined["mpjpe"] != pytest.approx(plain["mpjpe"], rel=1e-3)  # the humanoid followed the refined pose
    assert refined["fps_refine"] > 0 and refined["fps_refine_streaming"] > 0 and "fps_refine" not in plain
