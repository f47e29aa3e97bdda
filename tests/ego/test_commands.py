"""``anima ego`` on the command line: the actions, and clean errors."""

from anima.cli import main


def test_ego_lists_its_actions(capsys):
    assert main(["ego"]) == 2
    out = capsys.readouterr().out
    for action in ("render", "train", "eval", "failsafe", "run"):
        assert action in out


def test_eval_without_sequences_is_a_one_line_error(tmp_path, capsys):
    assert main(["ego", "eval", "--data", str(tmp_path)]) == 1
    assert "no ego sequences" in capsys.readouterr().err


def test_run_refuses_a_missing_video(tmp_path, capsys):
    assert main(["ego", "run", str(tmp_path / "none.mp4"), "-o", str(tmp_path / "o.mp4"),
                 "--run", str(tmp_path)]) == 1
    assert "posereg.pt" in capsys.readouterr().err  # the run has no checkpoint: said before any work


def test_a_method_of_the_other_task_is_refused_by_name(tmp_path, capsys):
    assert main(["ego", "eval", "--task", "forecast", "--method", "tracked", "--data", str(tmp_path)]) == 1
    assert "--task forecast takes --method hold or erd or aclstm, not 'tracked'" in capsys.readouterr().err
    assert main(["ego", "train", "--task", "estimate", "--method", "erd", "--data", str(tmp_path),
                 "--out", str(tmp_path / "run")]) == 1
    assert "--task estimate takes --method posereg" in capsys.readouterr().err


def test_tracked_eval_refuses_a_calibration_of_other_settings(tmp_path, capsys, walk_qpos):
    import numpy as np

    from anima.ego.dataset import save_sequence
    from tests.ego.test_posereg import _fake_sequence

    save_sequence(tmp_path / "07_00.npz", _fake_sequence(walk_qpos[:10], np.random.default_rng(0), size=64))
    assert main(["ego", "eval", "--data", str(tmp_path), "--method", "tracked", "--smooth", "0"]) == 1
    assert "recalibrate with `anima ego failsafe`" in capsys.readouterr().err  # the shipped one is for smooth 2
