"""The shipped imitation policies work right after install: listed, evaluated, rendered."""

import subprocess
import sys

import numpy as np
import pytest

from anima.imitate.evaluate import evaluate
from anima.imitate.runs import load_run, shipped_names


def test_walk_is_shipped_and_tracks_the_whole_clip():
    assert "walk" in shipped_names()
    cfg, policy, _state = load_run("walk")
    metrics = evaluate(cfg, policy, episodes=1)
    assert metrics["success_rate"] == 1.0 and metrics["mpjpe_mm"] < 50.0


def test_pretrained_command_lists_names():
    out = subprocess.run([sys.executable, "-m", "anima.cli", "pretrained"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and "walk:" in out.stdout


def test_render_writes_an_mp4_with_one_frame_per_step(tmp_path):
    import imageio.v3 as iio

    from anima.imitate.evaluate import run_episode
    from anima.imitate.render import render_episode
    from anima.sim.imitation import ImitationEnv

    cfg, policy, _ = load_run("walk")
    env = ImitationEnv(cfg.env_config())
    episode = run_episode(policy, env)
    episode.sim_qpos, episode.ref_qpos = episode.sim_qpos[:12], episode.ref_qpos[:12]  # keep the test short
    out = tmp_path / "walk.mp4"
    assert render_episode(cfg.humanoid, "walk", episode, out, width=160, height=120, side_offset=1.0) == 12
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape == (12, 120, 160, 3) and frames.std() > 5


@pytest.mark.parametrize("name", ["walk"])
def test_unknown_run_name_is_a_clear_error(name):
    with pytest.raises(FileNotFoundError, match="shipped"):
        load_run(name + "-no-such-run")
