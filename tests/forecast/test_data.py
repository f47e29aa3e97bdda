"""HumanEva-I loading, windows and bad-input errors (synthetic npz files; real data only where marked)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from anima.errors import MalformedFileError
from anima.forecast.data import (
    HUMANEVA,
    build_motion_data,
    joints_from_pose_vectors,
    load_humaneva,
    pose_vectors,
    windows,
)


def _write_npz(path, positions_3d):
    np.savez(path, positions_3d=np.array(pickle.loads(pickle.dumps(positions_3d)), dtype=object))
    return path


def _seq(t, j=15, seed=0):
    return np.random.default_rng(seed).normal(size=(t, j, 3)).astype(np.float32)


def test_pose_vectors_root_relative_and_inverse():
    pos = _seq(4)
    vec = pose_vectors(pos)
    assert vec.shape == (4, 42)
    np.testing.assert_allclose(vec[:, :3], pos[:, 1] - pos[:, 0], rtol=1e-6)
    back = joints_from_pose_vectors(vec)
    np.testing.assert_allclose(back, pos - pos[:, :1], atol=1e-6)


def test_windows_stride_and_full_only():
    seq = np.arange(10, dtype=np.float32)[:, None]
    w = windows(seq, 4, 3)
    assert w.shape == (3, 4, 1)  # starts 0, 3, 6 (9 would not fit)
    assert w[:, 0, 0].tolist() == [0, 3, 6]


def test_load_humaneva_split_exclusions_and_windows(tmp_path):
    data = {
        "Train/S1": {"Walking 1 chunk0": _seq(80), "Box 1 chunk1": _seq(30)},  # the short one is dropped
        "Train/S3": {"Walking 1 chunk0": _seq(200)},  # excluded take
        "Validate/S1": {"Jog 1 chunk0": _seq(105)},  # windows at 0, 15, 30
        "Validate/S3": {"Walking 1 chunk4": _seq(200)},  # excluded take
    }
    d = load_humaneva(_write_npz(tmp_path / "he.npz", data))
    assert len(d.train) == 1 and d.num_train_windows == 80 - 75 + 1
    assert d.test_windows.shape == (3, 75, 42)
    assert d.test_names[1] == "Validate/S1/Jog 1 chunk0 @15"
    batch = d.sample_train(5, np.random.default_rng(0))
    assert batch.shape == (5, 75, 42)


def test_wrong_joint_count_is_a_clear_error(tmp_path):
    path = _write_npz(tmp_path / "bad.npz", {"Train/S1": {"Walking 1 chunk0": _seq(80, j=17)}})
    with pytest.raises(MalformedFileError, match=r"Walking 1 chunk0: expected joint positions \[T, 15, 3\]"):
        load_humaneva(path)


def test_nan_is_a_clear_error(tmp_path):
    seq = _seq(80)
    seq[12, 3, 1] = np.nan
    path = _write_npz(tmp_path / "nan.npz", {"Validate/S2": {"Box 1 chunk0": seq}})
    with pytest.raises(MalformedFileError, match=r"NaN/inf.*frame 12"):
        load_humaneva(path)


def test_not_an_npz_is_a_clear_error(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_text("hello")
    with pytest.raises(MalformedFileError):
        load_humaneva(path)


def test_build_motion_data_generic_spec():
    spec = HUMANEVA
    d = build_motion_data(spec, {"a": np.zeros((75, 42), np.float32)}, {"b": np.zeros((150, 42), np.float32)})
    assert d.test_windows.shape == (6, 75, 42)  # starts 0..75 every 15


def test_real_humaneva_counts(data_dir):
    d = load_humaneva(data_dir / "pose3d" / "humaneva_i" / "data_3d_humaneva15.npz")
    assert d.test_windows.shape == (190, 75, 42)
    assert np.isfinite(d.test_windows).all()
