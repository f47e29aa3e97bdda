"""MAE / FAE / APD of motion synthesis on hand-computed examples (digest 2.4)."""

from __future__ import annotations

import numpy as np
import pytest

from anima.metrics.synthesis import HORIZON, fae, foot_sliding_mm, mae, segment_apd, synthesis_scores

D = 4


def _gt() -> np.ndarray:
    return np.linspace(-1.0, 1.0, HORIZON * D).reshape(HORIZON, D)


def test_mae_is_the_mean_over_samples_not_the_best():
    gt = _gt()
    near, far = gt.copy(), gt.copy()
    near[:, 0] += 1.0
    far[:, 0] += 3.0
    assert mae(np.stack([near, far]), gt) == pytest.approx(2.0)  # best-of would give 1.0
    assert fae(np.stack([near, far]), gt) == pytest.approx(2.0)


def test_frames_are_averaged_not_summed_and_joints_are_an_l2_norm():
    gt = _gt()
    pred = gt.copy()
    pred[:, 0] += 0.3
    pred[:, 1] -= 0.4
    assert mae(pred[None], gt) == pytest.approx(0.5)  # sum over frames: 30; sum over joints: 0.7
    assert fae(pred[None], gt) == pytest.approx(0.5)


def test_fae_reads_the_final_frame_and_mae_the_whole_horizon():
    gt = _gt()
    pred = gt.copy()
    pred[-1, 2] += 6.0 / 4  # only the 60th frame is wrong
    assert fae(pred[None], gt) == pytest.approx(1.5)
    assert mae(pred[None], gt) == pytest.approx(1.5 / HORIZON)
    pred = gt.copy()
    pred[0, 2] += 1.0  # only the first frame is wrong
    assert fae(pred[None], gt) == pytest.approx(0.0)


@pytest.mark.parametrize("frames", [HORIZON - 1, HORIZON + 1, 30])
def test_wrong_horizon_is_refused(frames):
    gt = np.zeros((frames, D))
    with pytest.raises(ValueError, match="horizon"):
        mae(gt[None], gt)
    with pytest.raises(ValueError, match="horizon"):
        fae(gt[None], gt)


def test_a_full_turn_of_a_hinge_is_no_error():
    gt = _gt()
    pred = gt + np.array([2 * np.pi, -2 * np.pi, 0.0, 4 * np.pi])
    assert mae(pred[None], gt) == pytest.approx(0.0, abs=1e-9)
    pred = gt.copy()
    pred[:, 0] += 2 * np.pi - 0.1  # 0.1 rad the other way round
    assert mae(pred[None], gt) == pytest.approx(0.1)


def test_segment_apd_hand_example():
    base = _gt()
    shifted = base.copy()
    shifted[:, 1] += 0.2
    # one pair: the L2 norm over the flattened 60 x D segment = sqrt(60) * 0.2
    assert segment_apd(np.stack([base, shifted])) == pytest.approx(np.sqrt(HORIZON) * 0.2)
    assert segment_apd(np.stack([base, base])) == pytest.approx(0.0)
    turned = base.copy()
    turned[:, 2] += 2 * np.pi  # a whole turn is the same pose; 2 pi - 0.2 is 0.2 the other way round
    assert segment_apd(np.stack([base, turned])) == pytest.approx(0.0, abs=1e-9)
    turned[:, 2] -= 0.2
    assert segment_apd(np.stack([base, turned])) == pytest.approx(np.sqrt(HORIZON) * 0.2)
    # three segments: the mean of the three pairs 0.2, 0.2 and 0 (not a sum, not over ordered pairs with i = j)
    assert segment_apd(np.stack([base, shifted, shifted])) == pytest.approx(np.sqrt(HORIZON) * 0.4 / 3)
    with pytest.raises(ValueError, match="segments"):
        segment_apd(np.stack([base[:30], shifted[:30]]))


def test_scores_average_windows():
    gt = np.stack([_gt(), _gt()])
    pred = gt[:, None].copy()
    pred[0, :, :, 0] += 1.0
    pred[1, :, :, 0] += 3.0
    scores = synthesis_scores(pred, gt)
    assert scores["mae"] == pytest.approx(2.0)
    assert scores["fae"] == pytest.approx(2.0)
    assert scores["apd"] == 0.0


def test_foot_sliding_averages_only_steps_with_the_foot_down_in_both_frames():
    xy = np.zeros((4, 2, 2))
    xy[:, 0, 0] = [0.0, 0.003, 0.007, 0.107]  # foot 0 slides 3 mm, 4 mm, then lifts and travels 100 mm
    xy[:, 1, 1] = [0.0, 0.5, 0.5, 0.5]  # foot 1 swings 0.5 m in the air, then stands still
    height = np.array([[0.0, 0.3], [0.01, 0.0], [0.015, 0.0], [0.2, 0.0]])
    # pairs with contact in both frames: foot 0 steps 1, 2 (3 mm, 4 mm); foot 1 steps 2, 3 (0 mm, 0 mm)
    assert foot_sliding_mm(xy, height) == pytest.approx((3 + 4 + 0 + 0) / 4)
    # a step into a reset is not a slide; a higher contact threshold counts foot 0's last step too
    assert foot_sliding_mm(xy, height, continuous=np.array([True, False, True])) == pytest.approx(3 / 2)
    assert foot_sliding_mm(xy, height, contact_height=0.25) == pytest.approx((3 + 4 + 100 + 0 + 0) / 5)


def test_foot_sliding_is_nan_without_contact_and_checks_shapes():
    assert np.isnan(foot_sliding_mm(np.zeros((3, 2, 2)), np.ones((3, 2))))
    with pytest.raises(ValueError, match="continuous"):
        foot_sliding_mm(np.zeros((3, 2, 2)), np.zeros((3, 2)), continuous=np.ones(3, bool))
