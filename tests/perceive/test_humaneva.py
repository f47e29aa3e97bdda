"""The HumanEva-I loader: splits, the validation carve, exclusions, clear errors; real-data checks skip without it."""

from __future__ import annotations

import numpy as np
import pytest

from anima.errors import MalformedFileError
from anima.perceive.humaneva import (
    FILE_2D,
    FILE_3D,
    MIN_CARVE_FRAMES,
    VAL_FRACTION,
    carve_validation,
    load_humaneva,
    read_takes,
)

from .conftest import write_humaneva


def test_splits_carve_the_tail_of_each_train_take(humaneva_folder):
    data = load_humaneva(humaneva_folder)
    assert {t.partition for t in data.train + data.val} == {"Train"}
    assert {t.partition for t in data.test} == {"Validate"}
    raw = np.load(humaneva_folder / FILE_3D, allow_pickle=True)["positions_3d"].item()
    head = next(t for t in data.train if t.subject == "S2" and t.name == "Box 1 chunk1")
    tail = next(t for t in data.val if t.subject == "S2" and t.name == "Box 1 chunk1 val")
    whole = raw["Train/S2"]["Box 1 chunk1"]
    assert head.num_frames + tail.num_frames == len(whole)
    assert tail.num_frames == round(VAL_FRACTION * len(whole))
    np.testing.assert_allclose(tail.joints[0], whole[head.num_frames])  # contiguous, no overlap
    assert tail.first_frame == head.num_frames
    assert tail.keypoints.shape == (3, tail.num_frames, 15, 2)
    assert tail.action == "Box"


def test_short_takes_stay_whole_in_train(humaneva_folder):
    takes = read_takes(humaneva_folder)
    short = [t for t in takes if t.partition == "Train"][:1]
    clipped = [type(short[0])(**{**short[0].__dict__, "joints": short[0].joints[: MIN_CARVE_FRAMES - 1],
                                 "keypoints": short[0].keypoints[:, : MIN_CARVE_FRAMES - 1]})]
    head, tail = carve_validation(clipped)
    assert tail == [] and head[0].num_frames == MIN_CARVE_FRAMES - 1


def test_excluded_takes_are_dropped(tmp_path):
    write_humaneva(tmp_path)
    d3 = np.load(tmp_path / FILE_3D, allow_pickle=True)["positions_3d"].item()
    d2 = np.load(tmp_path / FILE_2D, allow_pickle=True)["positions_2d"].item()
    d3["Validate/S3"]["Walking 1 chunk4"] = d3["Validate/S3"]["Walking 1 chunk0"]
    d2["Validate/S3"]["Walking 1 chunk4"] = d2["Validate/S3"]["Walking 1 chunk0"]
    np.savez(tmp_path / FILE_3D, positions_3d=d3)
    np.savez(tmp_path / FILE_2D, positions_2d=d2)
    names = {t.key for t in read_takes(tmp_path)}
    assert "Validate/S3/Walking 1 chunk0" in names and "Validate/S3/Walking 1 chunk4" not in names


def test_bad_files_name_the_file_and_take(tmp_path):
    write_humaneva(tmp_path)
    d2 = np.load(tmp_path / FILE_2D, allow_pickle=True)["positions_2d"].item()
    d2["Train/S1"]["Box 1 chunk1"][1] = d2["Train/S1"]["Box 1 chunk1"][1][:-3]
    np.savez(tmp_path / FILE_2D, positions_2d=d2)
    with pytest.raises(MalformedFileError, match=r"data_2d_humaneva15_gt.npz: Train/S1/Box 1 chunk1: camera C2"):
        read_takes(tmp_path)
    (tmp_path / FILE_3D).write_bytes(b"not an npz")
    with pytest.raises(MalformedFileError, match=r"data_3d_humaneva15\.npz"):
        read_takes(tmp_path)
    (tmp_path / FILE_3D).unlink()
    with pytest.raises(FileNotFoundError, match=r"data_3d_humaneva15\.npz"):
        read_takes(tmp_path)


def test_real_humaneva_is_meters_z_up_with_the_floor_at_zero(data_dir):
    folder = data_dir / "pose3d" / "humaneva_i"
    if not (folder / FILE_3D).is_file():
        pytest.skip("HumanEva-I not present")
    data = load_humaneva(folder)
    assert len(data.test) > 0 and len(data.val) > 0
    joints = np.concatenate([t.joints for t in data.train])
    assert np.mean(joints[:, 14, 2] > joints[:, 0, 2] + 0.5) > 0.99  # head ~0.7 m above the pelvis along +Z
    assert 0.03 < np.percentile(joints[:, [10, 13], 2], 5) < 0.12  # ankles a few cm above z = 0
