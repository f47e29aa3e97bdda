"""Forecasting baselines: window placement, hand-computed hold errors, the rollout, training and exact resume."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.ego.config import ForecastConfig
from anima.ego.dataset import EgoSequence, save_sequence
from anima.ego.forecast import (
    CHECKPOINT,
    evaluate_forecast,
    hold,
    load_forecaster,
    rollout,
    train_forecaster,
    window_starts,
)
from anima.ego.posereg import metric_dofs
from anima.ego.state import state_from_qpos
from anima.synthesize.models import build_model, default_arch
from tests.ego.test_posereg import _fake_sequence


class _FrameIndexEstimator:
    """Reads the frame index that each test flow frame carries and returns the true states there."""

    def __init__(self, qpos: np.ndarray):
        self.truth = state_from_qpos(qpos, 30.0)

    def states(self, flow: np.ndarray) -> np.ndarray:
        first = int(flow[0, 0, 0, 0])
        return self.truth[first : first + len(flow)]


def _indexed_sequence(qpos: np.ndarray) -> EgoSequence:
    flow = np.zeros((len(qpos), 2, 2, 2), np.float16)
    flow[..., 0] = np.arange(len(qpos))[:, None, None]
    return EgoSequence("07_00", {"qpos": qpos, "flow": flow, "fps": np.float32(30.0)})


def test_forecasts_start_every_second_while_three_seconds_fit():
    assert window_starts(150, 30, 90, 30) == [30, 60]
    assert window_starts(120, 30, 90, 30) == [30]
    assert window_starts(119, 30, 90, 30) == []


def test_holding_a_steadily_turning_joint_errs_by_the_hand_computed_mean(walk_qpos):
    qpos = np.tile(walk_qpos[:1], (150, 1)).astype(np.float32)
    dof = int(metric_dofs()[3])
    qpos[:, 7 + dof] += 0.01 * np.arange(150)  # 0.01 rad per frame on one joint
    res = evaluate_forecast(_FrameIndexEstimator(qpos), hold, [_indexed_sequence(qpos)])
    # hold repeats frame start - 1, so frame start + k is off by 0.01 (k + 1): mean over k < 30 and k < 90
    assert res["windows"] == 2
    assert res["metrics"]["e_pose_1s"] == pytest.approx(0.01 * 15.5, abs=1e-4)
    assert res["metrics"]["e_pose_3s"] == pytest.approx(0.01 * 45.5, abs=1e-4)


def test_rollout_reads_the_past_and_feeds_back_its_predictions():
    torch.manual_seed(0)
    cfg = ForecastConfig(hidden=16)
    net = build_model("erd", default_arch("erd", 4, cfg))
    past = torch.randn(2, 5, 4)
    out = rollout(net, past, 7)
    assert out.shape == (2, 7, 4)
    assert not torch.allclose(out, rollout(net, past.flip(1), 7))  # depends on the past's order
    state = net.initial_state(2, past)
    for t in range(5):
        pred, state = net.step(past[:, t], state)
    second, _ = net.step(pred, state)
    torch.testing.assert_close(out[:, :2], torch.stack([pred, second], dim=1))


@pytest.fixture(scope="module")
def takes(tmp_path_factory, walk_qpos) -> Path:
    folder = tmp_path_factory.mktemp("ego_forecast")
    rng = np.random.default_rng(0)
    for i, start in enumerate((0, 10, 20, 30, 40)):
        save_sequence(folder / f"02_{i:02d}.npz", _fake_sequence(walk_qpos[start : start + 40], rng))
    return folder


@pytest.mark.parametrize("model", ["erd", "aclstm"])
def test_training_learns_and_resumes_exactly(takes: Path, tmp_path: Path, model: str):
    cfg = ForecastConfig(model=model, past=10, future=20, stride=10, hidden=16, aclstm_hidden=16, aclstm_layers=1,
                         batch_size=4, steps_per_round=10, max_steps=30, lr=3e-3)
    whole = train_forecaster(cfg, takes, tmp_path / "whole")
    train_forecaster(dataclasses.replace(cfg, max_steps=10), takes, tmp_path / "split")
    resumed = train_forecaster(cfg, takes, tmp_path / "split", resume=True)
    assert resumed["step"] == whole["step"] == 30
    for key, value in whole["best_state"].items():
        torch.testing.assert_close(resumed["best_state"][key], value)
    log = [line for line in (tmp_path / "whole" / "log.jsonl").read_text().splitlines() if line]
    assert len(log) == 3 and np.isfinite(whole["best_val"])
    assert load_checkpoint(tmp_path / "whole" / CHECKPOINT)["format"] == "anima.ego.forecast/1"
    predictor = load_forecaster(tmp_path / "whole")
    past = np.zeros((10, 32), np.float32)
    assert predictor(past, 20).shape == (20, 32)
