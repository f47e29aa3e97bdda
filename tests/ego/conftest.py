"""Fixtures of the ego tests: a few frames of the shipped walk on cmu08, and tiny rendered takes."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def walk_qpos(walk) -> np.ndarray:
    """The shipped walk (02_01) retargeted onto cmu08 at 30 fps, as qpos [T, 39], grounded."""
    from anima.ego.world import clip_qpos
    from anima.humanoid import load_preset, retarget

    return clip_qpos(retarget(walk, load_preset("cmu08")).resample(30.0))


@pytest.fixture(scope="session")
def tiny_take(walk_qpos):
    """A 5-frame take chained from two 3-frame pieces of the walk (blend 1), rendered at 64 px."""
    from anima.ego.config import RenderConfig
    from anima.ego.dataset import render_take

    cfg = RenderConfig(blend=1, boxes=2, walls=1, preview=False)
    arrays, _ = render_take("02_00", [walk_qpos[40:43], walk_qpos[10:13]], ["02_01a", "02_01b"], cfg, seed=3)
    return arrays
