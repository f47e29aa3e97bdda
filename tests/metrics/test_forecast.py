"""Forecasting metrics on hand-computed cases, plus the zero-velocity reference of PROTOCOLS.md."""

from __future__ import annotations

import numpy as np
import pytest

from anima.metrics.forecast import ade, apd, fde, forecast_metrics, mmade, mmfde, multimodal_indices


def test_apd_hand_example():
    # three 1-frame, 2-D "trajectories": pairwise distances 5, 0, 5 -> mean 10/3
    pred = np.array([[[0.0, 0.0]], [[3.0, 4.0]], [[0.0, 0.0]]])
    assert apd(pred) == pytest.approx(10.0 / 3.0)
    assert apd(pred[:1]) == 0.0


def test_apd_uses_whole_trajectory_norm():
    # two 2-frame trajectories differing by (3, 0) then (0, 4): flattened L2 = 5 (not the 3.5 per-frame mean)
    a = np.zeros((2, 2))
    b = np.array([[3.0, 0.0], [0.0, 4.0]])
    assert apd(np.stack([a, b])) == pytest.approx(5.0)


def test_ade_fde_hand_example():
    gt = np.zeros((2, 2))
    s0 = np.array([[3.0, 4.0], [0.0, 0.0]])  # frame errors 5, 0 -> mean 2.5, final 0
    s1 = np.array([[1.0, 0.0], [0.0, 1.0]])  # frame errors 1, 1 -> mean 1.0, final 1
    pred = np.stack([s0, s1])
    assert ade(pred, gt) == pytest.approx(1.0)
    assert fde(pred, gt) == pytest.approx(0.0)  # min is taken per metric, over samples


def test_frame_error_is_full_vector_l2_not_mean_per_joint():
    # V = 6 (two joints), error (3, 4, 0) on joint 1 and 0 on joint 2: L2 of the 6-vector = 5
    gt = np.zeros((1, 6))
    pred = np.array([[[3.0, 4.0, 0.0, 0.0, 0.0, 0.0]]])
    assert ade(pred, gt) == pytest.approx(5.0)


def test_mmade_mmfde_hand_example():
    pred = np.array([[[0.0], [0.0]], [[2.0], [2.0]]])  # K=2, T=2, V=1
    gts = np.array([[[0.0], [1.0]], [[2.0], [4.0]]])  # two plausible futures
    # gt0: s0 errors (0, 1) -> 0.5, s1 (2, 1) -> 1.5: ADE 0.5, FDE min(1, 1) = 1
    # gt1: s0 (2, 4) -> 3, s1 (0, 2) -> 1: ADE 1, FDE min(4, 2) = 2
    assert mmade(pred, gts) == pytest.approx((0.5 + 1.0) / 2)
    assert mmfde(pred, gts) == pytest.approx((1.0 + 2.0) / 2)
    assert mmade(pred, gts[:1]) == pytest.approx(ade(pred, gts[0]))


def test_multimodal_indices_strict_threshold_and_self():
    poses = np.array([[0.0, 0.0], [0.3, 0.4], [0.0, 0.49], [2.0, 0.0]])
    idx = multimodal_indices(poses, 0.5)
    assert idx[0].tolist() == [0, 2]  # distance to 1 is exactly 0.5: excluded (strict)
    assert idx[3].tolist() == [3]
    assert all(i in row for i, row in enumerate(idx))


def test_forecast_metrics_averages_over_windows():
    rng = np.random.default_rng(0)
    preds = rng.normal(size=(3, 4, 5, 6))
    gts = rng.normal(size=(3, 5, 6))
    mm = [np.array([0, 1]), np.array([1]), np.array([2, 0])]
    out = forecast_metrics(preds, gts, mm)
    assert out["ade"] == pytest.approx(np.mean([ade(preds[i], gts[i]) for i in range(3)]))
    assert out["mmfde"] == pytest.approx(np.mean([mmfde(preds[i], gts[mm[i]]) for i in range(3)]))
    assert set(out) == {"apd", "ade", "fde", "mmade", "mmfde"}


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="NaN"):
        ade(np.full((2, 3, 4), np.nan), np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"\[T, V\]"):
        ade(np.zeros((2, 3, 4)), np.zeros((3, 5)))
    with pytest.raises(ValueError, match=r"\[K, T, V\]"):
        apd(np.zeros((3, 4)))


def test_zero_velocity_reference_humaneva(data_dir):
    """PROTOCOLS.md: 190 test windows; holding the last observed pose gives ADE 0.564, FDE 0.746."""
    from anima.forecast.data import load_humaneva
    from anima.forecast.evaluate import zero_velocity_metrics

    data = load_humaneva(data_dir / "pose3d" / "humaneva_i" / "data_3d_humaneva15.npz")
    assert data.test_windows.shape == (190, 75, 42)
    out = zero_velocity_metrics(data)
    assert round(out["ade"], 3) == 0.564
    assert round(out["fde"], 3) == 0.746
    assert out["apd"] == 0.0
