"""Small synthetic ETH/UCY-style data and a tiny model config shared by the traj tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anima.traj.config import ModelConfig

TINY = ModelConfig(d_model=16, num_heads=2, ff_dim=32, num_layers=1, z_dim=4, mlp_hidden=(16,), dropout=0.0)
"""A model small enough that a training step takes milliseconds."""


def write_track_file(path: Path, rows: list[tuple[float, float, float, float]]) -> Path:
    path.write_text("".join(f"{f:g}\t{i:g}\t{x:.3f}\t{y:.3f}\n" for f, i, x, y in rows))
    return path


def walkers(num_agents: int, frames: int, step: int = 10, start: int = 0, seed: int = 0,
            first_frame: int = 0) -> list[tuple[float, float, float, float]]:
    """Agents walking straight lines with a little noise; agent a spans grid frames start..start+frames-1."""
    rng = np.random.default_rng(seed)
    rows = []
    for a in range(num_agents):
        p0, v = rng.uniform(-5, 5, 2), rng.uniform(-0.5, 0.5, 2)
        for f in range(frames):
            x, y = p0 + f * v + 0.02 * rng.normal(size=2)
            rows.append((first_frame + (start + f) * step, a + 1, x, y))
    return rows


@pytest.fixture
def synthetic_scene(tmp_path) -> Path:
    """An eth_ucy-like root with one scene 'eth' holding train/val/test files of straight walkers."""
    root = tmp_path / "eth_ucy"
    for split, seed in (("train", 1), ("val", 2), ("test", 3)):
        folder = root / "eth" / split
        folder.mkdir(parents=True)
        write_track_file(folder / f"walk_{split}.txt", walkers(4, 30, seed=seed))
    return root
