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


def test_version(capsys):
    from importlib.metadata import version

    import pytest

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"anima {version('anima')}"


EXAMPLE_COMMANDS = ("info", "replay", "imitate", "evaluate", "render", "plot", "pretrained", "forecast", "traj",
                    "design", "data", "view")


def _parsers(parser, path=()):
    """(command path, parser) for every parser and subparser under ``parser``."""
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_command_help_shows_an_example_of_itself():
    from anima.cli import build_parser

    checked = 0
    for path, parser in _parsers(build_parser()):
        if not path or path[0] not in EXAMPLE_COMMANDS:
            continue
        help_text = parser.format_help()
        assert "example: anima " + path[0] in help_text, f"anima {' '.join(path)} --help has no example"
        checked += 1
    assert checked >= 20
