"""The shipped tracker works right after install: it follows the walk shipped with anima (CMU 02_01, a
clip of its train split) to the end, on a machine without the datasets."""

import json

from anima.cli import main
from anima.paths import MOCAP_ASSETS
from anima.track.runs import shipped_names


def test_shipped_tracker_follows_the_shipped_walk(tmp_path, capsys):
    assert "tracker" in shipped_names()
    assert main(["track", "eval", "tracker", "--clips", str(MOCAP_ASSETS / "02_01.amc"), "--cache-dir",
                 str(tmp_path / "cache"), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    clip = metrics["per_clip"][0]
    # measured 29.1 mm over all 86 frames (docs/results/track.md); a flipped frame or a broken file falls
    assert clip["success"] and clip["tracked_frames"] == clip["frames"] == 86
    assert metrics["mpjpe_mm"] < 45.0
