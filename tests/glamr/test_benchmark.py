"""The benchmark generator: determinism, the crop visibility rule, estimates, keypoints, npz round trip."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from anima.errors import MalformedFileError
from anima.glamr.benchmark import (
    SCHEMA_VERSION,
    camera_path,
    clip_paths,
    crop_visible,
    load_sequence,
    long_occlusions,
    make_sequence,
    save_sequence,
)
from anima.glamr.config import BenchmarkConfig
from anima.glamr.geometry import project
from anima.motion.rotations import quat_to_matrix


def test_deterministic_per_seed(walk30, sequence):
    again = make_sequence(walk30, 0, BenchmarkConfig())
    for key, value in sequence.arrays.items():
        np.testing.assert_array_equal(value, again.arrays[key], err_msg=key)
    other = make_sequence(walk30, 1, BenchmarkConfig())
    assert not np.allclose(other["cam_trans"], sequence["cam_trans"])


def test_crop_rule_hand_example():
    # 17 joints spread over a 100 x 200 px box at x in [100, 200], y in [100, 300]
    kp = np.stack(np.meshgrid(np.linspace(100, 200, 17), [100.0]), -1).reshape(1, 17, 2).repeat(3, 0)
    kp[:, :, 1] = np.linspace(100, 300, 17)
    windows = np.array([[0, 0, 400, 400],  # everything inside
                        [150, 0, 550, 400],  # half of the box cut away
                        [105, 0, 505, 400]])  # 95 % of the box and 16 of 17 joints inside
    front = np.ones(3, dtype=bool)
    np.testing.assert_array_equal(crop_visible(kp, front, windows, margin=0.0), [True, False, True])
    np.testing.assert_array_equal(crop_visible(kp, ~front, windows, margin=0.0), [False, False, False])


def test_long_occlusions_lengths():
    rng = np.random.default_rng(3)
    cfg = BenchmarkConfig()
    hidden = long_occlusions(900, rng, cfg)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hidden.astype(int), [0]])))
    lengths = edges[1::2] - edges[::2]
    assert len(lengths) >= 1 and lengths.max() <= 300  # spans may merge; each drawn span is 5..200 frames


def test_visibility_masks_estimates_and_keypoints(sequence):
    vis = sequence["visible"]
    assert 0 < vis.sum() < len(vis)
    np.testing.assert_array_equal(vis, sequence["in_crop"] & ~sequence["span_occluded"])
    for key in ("est_root_pos", "est_root_quat", "est_angles"):
        assert np.isnan(sequence[key][~vis]).all() and np.isfinite(sequence[key][vis]).all(), key
    assert (sequence["kp2d_conf"][~vis] == 0).all()
    assert (sequence["kp2d_conf"][vis] > 0).mean() > 0.8


def test_noise_free_estimates_are_the_truth_in_camera_frame(clean_sequence):
    s, vis = clean_sequence, clean_sequence["visible"]
    rot, trans = s["cam_rot"][vis].astype(np.float64), s["cam_trans"][vis].astype(np.float64)
    world = np.einsum("tji,tj->ti", rot, s["est_root_pos"][vis] - trans)  # R^T (p_c - t)
    np.testing.assert_allclose(world, s["gt_root_pos"][vis], atol=1e-4)
    cam_root = rot @ quat_to_matrix(s["gt_root_quat"][vis].astype(np.float64))
    np.testing.assert_allclose(quat_to_matrix(s["est_root_quat"][vis].astype(np.float64)), cam_root, atol=1e-4)
    np.testing.assert_allclose(s["est_angles"][vis], s["gt_angles"][vis], atol=1e-6)
    kp = project(s["gt_joints"].astype(np.float64), s["cam_rot"], s["cam_trans"], s["intrinsics"])
    np.testing.assert_allclose(s["kp2d"][vis], kp[vis], atol=1e-2)


def test_noise_has_the_configured_size(walk30):
    noisy = make_sequence(walk30, 0, dataclasses.replace(BenchmarkConfig(), pose_noise_deg=10.0, kp_outlier_rate=0.0))
    vis = noisy["visible"]
    err = np.rad2deg(noisy["est_angles"][vis] - noisy["gt_angles"][vis])
    assert err.std() == pytest.approx(10.0, rel=0.1)


@pytest.mark.parametrize("kind", ["walk-along", "orbit", "pan"])
def test_camera_paths_are_smooth_and_keep_distance(walk30, kind):
    cfg = BenchmarkConfig()
    eye, aim = camera_path(kind, walk30.root_pos, np.random.default_rng(0), cfg)
    dist = np.linalg.norm((eye - aim)[:, :2], axis=1)
    speed = np.linalg.norm(np.diff(eye, axis=0), axis=1) * cfg.fps
    assert speed.max() < 3.0  # m/s: no teleporting camera
    if kind == "pan":
        assert np.ptp(eye[:, :2], axis=0).max() < 0.2  # stands still up to hand-held jitter
    else:
        assert cfg.distance[0] - 0.3 < dist.min() and dist.max() < cfg.distance[1] + 0.3


def test_npz_round_trip_and_schema_errors(tmp_path, sequence):
    path = tmp_path / "s.npz"
    save_sequence(path, sequence)
    back = load_sequence(path)
    assert str(back["schema"]) == SCHEMA_VERSION and back.name == "02_01"
    np.testing.assert_array_equal(back["gt_joints"], sequence["gt_joints"])
    joints = back.eval_joints(back["gt_root_pos"], back["gt_root_quat"], back["gt_angles"])
    np.testing.assert_allclose(joints, sequence["gt_joints"], atol=1e-4)  # the stored skeleton is complete
    broken = dict(sequence.arrays)
    broken["gt_angles"] = broken["gt_angles"][:-1]
    np.savez(tmp_path / "bad.npz", **broken)
    with pytest.raises(MalformedFileError, match=r"bad\.npz.*gt_angles"):
        load_sequence(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_text("no")
    with pytest.raises(MalformedFileError, match=r"junk\.npz"):
        load_sequence(tmp_path / "junk.npz")


def test_clip_list_names_missing_line(tmp_path):
    (tmp_path / "a.amc").write_text("")
    listing = tmp_path / "list.txt"
    listing.write_text("a.amc\n# comment\nmissing.amc\n")
    with pytest.raises(MalformedFileError, match=r"list.txt:3"):
        clip_paths([listing])
    listing.write_text("a.amc\n")
    assert clip_paths([listing]) == [(tmp_path / "a.amc").resolve()]
