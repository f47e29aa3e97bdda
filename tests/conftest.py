"""Shared fixtures. Tests that read ``../shared/data`` use ``data_dir`` and skip cleanly without it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from anima.paths import data_root  # noqa: E402


@pytest.fixture(scope="session")
def data_dir() -> Path:
    root = data_root()
    if root is None:
        pytest.skip("shared data not available (set $ANIMA_DATA)")
    return root
