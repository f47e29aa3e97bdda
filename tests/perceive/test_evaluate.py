"""``perceive eval``: frame-weighted averages, the action tables, seeded noisy input, the sole offset."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.perceive.evaluate import _mean, evaluate, input_keypoints, sequence_metrics, sole_offset_m
from anima.perceive.humaneva import load_humaneva
from anima.perceive.lifter import CausalLifter, LifterArch

from .conftest import synthetic_cameras, synthetic_motion


def test_averages_weight_each_sequence_by_its_frames():
    rows = [{m: (10.0, 1) for m in ("mpjpe", "pa_mpjpe", "accel", "fs", "gp", "gt_fs", "gt_gp")},
            {m: (40.0, 3) for m in ("mpjpe", "pa_mpjpe", "accel", "fs", "gp", "gt_fs", "gt_gp")}]
    assert _mean(rows)["mpjpe"] == pytest.approx((10.0 + 3 * 40.0) / 4)


def test_perfect_estimate_scores_zero_and_its_foot_metrics_equal_the_truth():
    gt = synthetic_motion(30)
    m = sequence_metrics(gt, gt, sole_m=0.09)
    assert m["mpjpe"][0] == 0.0 and m["pa_mpjpe"][0] == pytest.approx(0.0, abs=1e-9) and m["accel"] == (0.0, 28)
    assert m["fs"] == m["gt_fs"] and m["gp"] == m["gt_gp"]
    sunk = gt - np.array([0.0, 0.0, 0.05])
    assert sequence_metrics(sunk, gt, sole_m=0.09)["gp"][0] == pytest.approx(50.0, abs=1e-6)  # soles 0 -> -5 cm


def test_noisy_input_is_seeded_per_sequence(humaneva_folder):
    take = load_humaneva(humaneva_folder).test[0]
    a, ca = input_keypoints(take, 1, "noisy")
    b, cb = input_keypoints(take, 1, "noisy")
    c, _ = input_keypoints(take, 2, "noisy")
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ca, cb)
    assert not np.allclose(a, c + (take.keypoints[1] - take.keypoints[2]))
    clean, conf = input_keypoints(take, 1, "clean")
    np.testing.assert_array_equal(clean, take.keypoints[1])
    assert np.all(conf == 1)


def test_evaluate_reports_the_protocol_and_every_action(humaneva_folder):
    data = load_humaneva(humaneva_folder)
    cams = {f"S{s}/C{c + 1}": cam for s in (1, 2, 3) for c, cam in enumerate(synthetic_cameras())}
    torch.manual_seed(0)
    model = CausalLifter(LifterArch((3,), channels=8, dropout=0.0))
    res = evaluate(model, data.test, cams, "clean", sole_offset_m(data.all_train_takes()))
    assert set(res["per_action"]) == {"Walk", "Box"} and set(res["every_action"]) == {"Walking", "Box"}
    assert res["sequences"] == 3 * len(data.test) and res["fps"] > 0
    assert res["mpjpe"] == pytest.approx(res["all_actions"]["mpjpe"])  # only protocol actions here
    assert 0.05 < res["sole_offset_m"] < 0.12
