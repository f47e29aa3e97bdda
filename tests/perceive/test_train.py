"""KinPose training: windows line up with their targets, virtual views look at the body, resume is exact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.perceive.config import TrainConfig
from anima.perceive.corruption import CorruptionConfig
from anima.perceive.humaneva import load_humaneva
from anima.perceive.lifter import input_features
from anima.perceive.train import View, WindowSampler, build_data, cmu_virtual_views, export_weights, train

from .conftest import synthetic_cameras, synthetic_motion

TINY = TrainConfig(max_steps=4, steps_per_round=2, batch_size=4, outputs_per_window=4, widths=(3, 3), channels=8,
                   cmu_views=1, cmu_fraction=0.5)


def _cameras() -> dict:
    return {f"S{s}/C{c + 1}": cam for s in (1, 2, 3) for c, cam in enumerate(synthetic_cameras())}


def test_a_window_ends_at_its_last_target_frame_and_repeats_frame_zero_before_the_start():
    cam = synthetic_cameras()[0]
    joints = synthetic_motion(30)
    view = View("v", cam, joints, cam.project(joints))
    sampler = WindowSampler([view], receptive_field=9, outputs=4)
    features, target = sampler.window(0, 2, False, np.random.default_rng(0), CorruptionConfig())
    expected = input_features(view.keypoints, np.ones((30, 15)), cam)
    assert features.shape == (4 + 8, expected.shape[1]) and target.shape == (4, 15, 3)
    np.testing.assert_allclose(features[-1], expected[5], atol=1e-6)  # last output frame 2 + 4 - 1 = 5
    np.testing.assert_allclose(features[:7], np.repeat(expected[:1], 7, axis=0), atol=1e-6)  # before frame 0
    np.testing.assert_allclose(target, view.relative()[2:6], atol=1e-6)


def test_virtual_views_look_at_the_body_from_a_camera_like_the_recovered_ones():
    clips = {"walk": synthetic_motion(50), "box": synthetic_motion(40, phase=1.0)}
    cams = _cameras()
    views = cmu_virtual_views(clips, cams, np.array([0.3, 0.0, 0.9]), per_clip=3, seed=0)
    assert len(views) == 6 and len({v.camera.center.tobytes() for v in views}) == 6
    heights = [c.center[2] for c in cams.values()]
    for v in views:
        assert min(heights) * 0.89 <= v.camera.center[2] <= max(heights) * 1.11
        depth = v.camera.to_camera(v.joints)[..., 2]
        assert depth.min() > 1.0  # in front of the camera
        pelvis = v.keypoints[:, 0].mean(0)
        np.testing.assert_allclose(pelvis, v.camera.K[:2, 2], atol=40.0)  # aimed at the mean pelvis
    again = cmu_virtual_views(clips, cams, np.array([0.3, 0.0, 0.9]), per_clip=3, seed=0)
    np.testing.assert_array_equal(again[4].keypoints, views[4].keypoints)


@pytest.fixture
def tiny_data(humaneva_folder):
    clips = {"walk": synthetic_motion(60)}
    return build_data(TINY, load_humaneva(humaneva_folder), _cameras(), clips)


def test_resume_is_exact_and_export_keeps_the_picked_weights(tiny_data, tmp_path):
    straight = train(TINY, tiny_data, tmp_path / "straight")
    train(dataclasses.replace(TINY, max_steps=2), tiny_data, tmp_path / "resumed")
    resumed = train(TINY, tiny_data, tmp_path / "resumed", resume=True)
    assert straight["step"] == resumed["step"] == 4
    for key, value in straight["state"].items():
        torch.testing.assert_close(resumed["state"][key], value, rtol=0, atol=0, msg=key)
    assert resumed["best_val"] == straight["best_val"]
    assert (tmp_path / "resumed" / "log.jsonl").read_text().count("\n") == 2
    export_weights(straight, tmp_path / "small.pt")
    small = load_checkpoint(tmp_path / "small.pt")
    assert "optimizer" not in small and small["sole_offset_m"] == pytest.approx(straight["sole_offset_m"])
    torch.testing.assert_close(small["best_state"], straight["best_state"])
