import subprocess
import sys

from anima.cli import main
from tests.motion.conftest import SKELETON_08, WALK_AMC


def test_info_prints_key_values(capsys):
    assert main(["info", str(WALK_AMC), "--skeleton", str(SKELETON_08)]) == 0
    out = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines())
    assert out["frames"] == "343" and out["fps"] == "120" and out["joints"] == "31"
    assert out["duration"] == f"{342 / 120:.3f}"


def test_bad_file_one_line_error_nonzero_and_no_partial_mp4(tmp_path):
    bad = tmp_path / "bad.amc"
    lines = WALK_AMC.read_text().splitlines()
    bad.write_text("\n".join(lines[:300]) + "\nlowerback nan 1 2\n")
    out = tmp_path / "out.mp4"
    proc = subprocess.run([sys.executable, "-m", "anima.cli", "replay", str(bad), "--skeleton", str(SKELETON_08),
                           "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 1
    err_lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("anima:")]
    assert len(err_lines) == 1 and str(bad) in err_lines[0] and ":301:" in err_lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_replay_default_clip(tmp_path, capsys):
    out = tmp_path / "walk.mp4"
    assert main(["replay", "-o", str(out), "--fps", "10"]) == 0
    assert out.stat().st_size > 1000
