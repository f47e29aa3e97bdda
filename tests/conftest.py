"""Shared fixtures. Tests that read ``../shared/data`` use ``data_dir`` and skip cleanly without it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from anima.paths import data_root


@pytest.fixture(scope="session")
def data_dir() -> Path:
    root = data_root()
    if root is None:
        pytest.skip("shared data not available (set $ANIMA_DATA)")
    return root


@pytest.fixture(scope="session")
def walk():
    """The shipped CMU walk (02_01) on the subject-8 skeleton: the default clip everywhere."""
    from anima.motion import load_motion
    from anima.paths import MOCAP_ASSETS

    return load_motion(MOCAP_ASSETS / "02_01.amc", skeleton=MOCAP_ASSETS / "08.asf")
