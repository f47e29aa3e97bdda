"""PoseReg: output shape and dependence on the flow, validation carving, learning, exact resume."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint
from anima.ego.config import TrainConfig
from anima.ego.dataset import FORMAT, EgoSequence, load_folder, save_sequence
from anima.ego.posereg import Arch, PoseReg, evaluate, load_model, split_train_val, train
from anima.ego.state import STATE_DIM


def _fake_sequence(qpos: np.ndarray, rng: np.random.Generator, size: int = 16) -> dict[str, np.ndarray]:
    """Real walk states with a synthetic flow that shows the 32 hinge angles (normalized) as 4 x 4 blocks of
    ``size / 4`` pixels in its two channels, plus noise: a video the angles can be read from, so a working
    trainer learns them (16 px instead of the camera's 64 keeps the test fast; the network takes any size)."""
    t = len(qpos)
    angles = qpos[:, 7:]
    angles = (angles - angles.mean(0)) / np.maximum(angles.std(0), 1e-3)
    blocks = angles.reshape(t, 4, 4, 2)
    flow = np.kron(blocks, np.ones((1, size // 4, size // 4, 1))) + 0.05 * rng.standard_normal((t, size, size, 2))
    zeros3, quat = np.zeros((t, 3), np.float32), np.tile([1.0, 0, 0, 0], (t, 1)).astype(np.float32)
    return {"frames": np.zeros((t, size, size, 3), np.uint8), "flow": flow.astype(np.float16),
            "qpos": qpos.astype(np.float32), "qvel": np.zeros((t, 38), np.float32), "head_pos": zeros3,
            "head_quat": quat, "camera_pos": zeros3, "camera_quat": quat, "fps": np.float32(30.0),
            "clips": np.array(["fake"]), "clip_starts": np.array([0]), "subject": np.array("02"),
            "size": np.int64(size), "fovy": np.float32(90.0), "seed": np.int64(0), "format": np.array(FORMAT)}


@pytest.fixture(scope="module")
def fake_data(tmp_path_factory, walk_qpos) -> Path:
    folder = tmp_path_factory.mktemp("ego_fake")
    rng = np.random.default_rng(0)
    for i, start in enumerate((0, 20, 40, 55)):
        save_sequence(folder / f"02_{i:02d}.npz", _fake_sequence(walk_qpos[start : start + 24], rng))
    return folder


def _cfg(**kw) -> TrainConfig:
    base = dict(window=8, batch_size=2, steps_per_round=3, val_every=4, feature=16, hidden=8, lr=3e-3, pool=1)
    return TrainConfig(**{**base, **kw})


def test_output_shape_and_dependence_on_flow():
    torch.manual_seed(0)
    net = PoseReg(Arch(64, 16, 8, pool=4))
    flow = torch.randn(2, 5, 2, 64, 64)
    out = net(flow)
    assert out.shape == (2, 5, STATE_DIM)
    changed = flow.clone()
    changed[0, 4] += 3.0  # a later frame changes earlier outputs: the LSTM is bidirectional
    again = net(changed)
    assert not torch.allclose(again[0, 0], out[0, 0]) and torch.allclose(again[1], out[1])


def test_validation_is_every_nth_sequence_by_name():
    seqs = [EgoSequence(f"{i:02d}", {}) for i in (5, 1, 4, 2, 3, 0)]
    fit, val = split_train_val(seqs, 3)
    assert [s.name for s in val] == ["02", "05"]
    assert sorted(s.name for s in fit) == ["00", "01", "03", "04"]


def test_resume_is_exact(tmp_path: Path, fake_data: Path):
    straight = train(_cfg(max_steps=4, steps_per_round=2), fake_data, tmp_path / "a")
    train(_cfg(max_steps=2, steps_per_round=2), fake_data, tmp_path / "b")
    resumed = train(_cfg(max_steps=4, steps_per_round=2), fake_data, tmp_path / "b", resume=True)
    a, b = load_checkpoint(tmp_path / "a" / "posereg.pt"), load_checkpoint(tmp_path / "b" / "posereg.pt")
    assert a["step"] == b["step"] == 4
    for key, value in a["state"].items():
        assert torch.equal(value, b["state"][key]), key
    assert straight["best_val"] == resumed["best_val"]


@pytest.mark.slow
def test_training_learns_a_readable_state(tmp_path: Path, fake_data: Path):
    cfg = _cfg(max_steps=150, steps_per_round=50, batch_size=4, feature=32, hidden=32)
    result = train(cfg, fake_data, tmp_path / "c")
    log = [json.loads(line) for line in (tmp_path / "c" / "log.jsonl").read_text().splitlines()]
    assert log[-1]["train_loss"] < log[0]["train_loss"] and result["best_step"] > 0
    model, seqs = load_model(tmp_path / "c"), load_folder(fake_data)
    learned, ignorant = evaluate(model, seqs), evaluate(model, seqs, method="mean-pose")
    assert set(learned["metrics"]) == {"e_pose", "e_vel", "a_accl", "a_accl_gt"} and learned["sequences"] == 4
    assert learned["metrics"]["e_pose"] < 0.6 * ignorant["metrics"]["e_pose"]
