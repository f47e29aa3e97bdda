"""Synthetic HumanEva-format data: a 15-joint body walking in place, seen by three known cameras.

Nothing from the real dataset is used (it may not be redistributed); the files have the VideoPose3D layout.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anima.glamr.geometry import look_at
from anima.perceive.cameras import Camera
from anima.perceive.humaneva import FILE_2D, FILE_3D

REST = np.array([
    [0.0, 0.0, 0.90], [0.0, 0.0, 1.35], [-0.18, 0.0, 1.33], [-0.20, 0.0, 1.07], [-0.21, 0.0, 0.82],
    [0.18, 0.0, 1.33], [0.20, 0.0, 1.07], [0.21, 0.0, 0.82], [-0.09, 0.0, 0.88], [-0.10, 0.0, 0.48],
    [-0.10, 0.0, 0.09], [0.09, 0.0, 0.88], [0.10, 0.0, 0.48], [0.10, 0.0, 0.09], [0.0, 0.0, 1.62],
])  # fmt: skip
"""A standing 15-joint body (HumanEva order), facing -y: its left (index 2, 8) at -x."""


def synthetic_motion(frames: int, phase: float = 0.0) -> np.ndarray:
    """World joints ``[T, 15, 3]``: arms and legs swinging, the body drifting along +x."""
    t = np.arange(frames)[:, None] / 60.0
    joints = np.repeat(REST[None], frames, axis=0).copy()
    swing = 0.15 * np.sin(2 * np.pi * 1.2 * t + phase)
    for j, sign in ((4, 1), (7, -1), (10, -1), (13, 1), (3, 0.5), (6, -0.5), (9, -0.5), (12, 0.5)):
        joints[:, j, 1] += sign * swing[:, 0]
    joints[:, :, 0] += 0.3 * t
    return joints


def synthetic_cameras() -> list[Camera]:
    eyes = np.array([[0.0, -4.0, 1.5], [3.5, 2.0, 1.4], [-3.5, 2.5, 1.6]])
    rot, trans = look_at(eyes, np.tile([0.3, 0.0, 1.0], (3, 1)))
    ks = [np.array([[760.0, 0.0, 300.0], [0.0, 758.0, 232.0], [0.0, 0.0, 1.0]]),
          np.array([[690.0, 0.0, 260.0], [0.0, 688.0, 224.0], [0.0, 0.0, 1.0]]),
          np.array([[720.0, 0.0, 318.0], [0.0, 722.0, 218.0], [0.0, 0.0, 1.0]])]
    dists = [np.array([-0.27, -0.1]), np.array([-0.38, 0.17]), np.array([-0.3, 0.5])]
    return [Camera(k, r, tr, d) for k, r, tr, d in zip(ks, rot, trans, dists, strict=True)]


def write_humaneva(folder: Path, frames: int = 120) -> dict[str, dict[str, np.ndarray]]:
    """Both npz files in ``folder``: per subject 2 Train and 2 Validate takes; returns the 3D dict."""
    cams = synthetic_cameras()
    d3: dict[str, dict[str, np.ndarray]] = {}
    d2: dict[str, dict[str, list[np.ndarray]]] = {}
    for i, part in enumerate(("Train", "Validate")):
        for s, subject in enumerate(("S1", "S2", "S3")):
            group = f"{part}/{subject}"
            d3[group], d2[group] = {}, {}
            for k, take in enumerate(("Walking 1 chunk0", "Box 1 chunk1")):
                joints = synthetic_motion(frames + 10 * k, phase=i + s + k).astype(np.float32)
                d3[group][take] = joints
                d2[group][take] = [c.project(joints.astype(np.float64)).astype(np.float32) for c in cams]
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / FILE_3D, positions_3d=d3)
    np.savez(folder / FILE_2D, positions_2d=d2, metadata={"layout_name": "humaneva15", "num_joints": 15})
    return d3


@pytest.fixture
def humaneva_folder(tmp_path: Path) -> Path:
    write_humaneva(tmp_path / "humaneva_i")
    return tmp_path / "humaneva_i"
