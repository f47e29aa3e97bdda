"""Short clips for the tracker tests: slices of the shipped CMU clips on subject 8, written as AMC files
(parsing a 1 s clip keeps each test fast)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from anima.paths import MOCAP_ASSETS


def write_short_amc(out: Path, source: str = "02_01.amc", first: int = 0, frames: int = 90) -> Path:
    """``frames`` source frames (120 Hz) of a shipped clip from frame ``first``, with 08.asf beside it."""
    text = (MOCAP_ASSETS / source).read_text()
    header, *blocks = re.split(r"(?m)^(?=\d+\s*$)", text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header + "".join(blocks[first:first + frames]))
    if not (out.parent / "08.asf").exists():
        shutil.copy(MOCAP_ASSETS / "08.asf", out.parent / "08.asf")
    return out


@pytest.fixture
def clip_dir(tmp_path) -> Path:
    """A folder of two short clips (a walk and a different stretch of the same walk) and their ASF."""
    folder = tmp_path / "clips"
    write_short_amc(folder / "walk_a.amc", first=0)
    write_short_amc(folder / "walk_b.amc", first=200)
    return folder
