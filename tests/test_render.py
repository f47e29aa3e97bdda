import imageio.v3 as iio
import numpy as np
import pytest

from anima.motion.replay import replay


def test_replay_writes_mp4_with_expected_frames(walk, tmp_path):
    clip = walk.slice(0, 121)  # 1 s at 120 Hz -> 31 frames at 30 Hz
    out, png = tmp_path / "walk.mp4", tmp_path / "walk.png"
    stats = replay(clip, out, fps=30, png=png)
    assert stats["frames"] == 31
    frames = iio.imread(out, plugin="pyav") if _has_pyav() else np.stack(list(iio.imiter(out)))
    assert frames.shape == (31, 240, 320, 3)
    assert frames.std() > 5  # not a blank video
    assert iio.imread(png).shape == (240, 320, 3)


def _has_pyav():
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def test_failed_render_leaves_no_file(walk, tmp_path, monkeypatch):
    import anima.render as render

    def boom(*args, **kwargs):
        raise RuntimeError("encoder died")

    out = tmp_path / "x.mp4"
    monkeypatch.setattr(render.Renderer, "render", boom)
    with pytest.raises(RuntimeError):
        replay(walk.slice(0, 20), out)
    assert list(tmp_path.iterdir()) == []
