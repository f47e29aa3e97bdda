"""``anima ego`` on the command line: the four actions, and clean errors."""

from anima.cli import main


def test_ego_lists_its_actions(capsys):
    assert main(["ego"]) == 2
    out = capsys.readouterr().out
    for action in ("render", "train", "eval", "run"):
        assert action in out


def test_eval_without_sequences_is_a_one_line_error(tmp_path, capsys):
    assert main(["ego", "eval", "--data", str(tmp_path)]) == 1
    assert "no ego sequences" in capsys.readouterr().err


def test_run_refuses_a_missing_video(tmp_path, capsys):
    assert main(["ego", "run", str(tmp_path / "none.mp4"), "-o", str(tmp_path / "o.mp4"),
                 "--run", str(tmp_path)]) == 1
    assert "posereg.pt" in capsys.readouterr().err  # the run has no checkpoint: said before any work
