"""Which shared clips the data sweep tests read (``tests/motion/test_readers.py``, ``tests/humanoid``)."""

from __future__ import annotations

import os
from pathlib import Path

EVERY_CLIP = os.environ.get("ANIMA_TEST_EVERY_CLIP") == "1"


def clip_sweep(clips: list[Path], every: int = 4) -> list[Path]:
    """The clips a data sweep test reads: all of them with ``ANIMA_TEST_EVERY_CLIP=1``, else the first clip of
    every folder (every rig and format) and every ``every``-th of the sorted rest, so the default suite stays
    within its time (the full sweep over ~280 clips is ~5 of its minutes on 2 cores)."""
    if EVERY_CLIP:
        return list(clips)
    first_of_folder = {}
    for path in clips:
        first_of_folder.setdefault(path.parent, path)
    chosen = set(first_of_folder.values()) | set(clips[::every])
    return [path for path in clips if path in chosen]
