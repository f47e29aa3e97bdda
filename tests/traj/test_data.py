"""The ETH/UCY reader: frame step, windows and their counts, malformed input, and the real protocol counts."""

from __future__ import annotations

import numpy as np
import pytest

from anima.errors import MalformedFileError
from anima.traj.data import (
    OBS_LEN,
    PRED_LEN,
    count_items,
    infer_frame_step,
    load_folder,
    load_split,
    read_track,
    rotate,
    track_windows,
)
from tests.traj.conftest import walkers, write_track_file


def test_frame_step_is_inferred(tmp_path):
    assert infer_frame_step(np.array([0, 10, 20, 40])) == 10
    assert infer_frame_step(np.array([5.0])) == 1.0
    track = read_track(write_track_file(tmp_path / "a.txt", walkers(1, 25, step=6, first_frame=3)))
    assert track.step == 6 and track.first_frame == 3 and track.pos.shape == (25, 1, 2)


def test_window_counts_on_a_small_file(tmp_path):
    # agent 1 on grid frames 0..24 (25 frames -> 6 windows), agent 2 on 3..22 (20 frames -> 1 window),
    # agent 3 on 10..28 (19 frames -> 0 windows). Windows exist for starts 0..5 (agent 1 only, plus agent 2 at
    # start 3) and none for agent 3.
    rows = walkers(1, 25)
    rows += [(f, 2, x, y) for f, _, x, y in walkers(1, 20, start=3, seed=1)]
    rows += [(f, 3, x, y) for f, _, x, y in walkers(1, 19, start=10, seed=2)]
    windows = track_windows(read_track(write_track_file(tmp_path / "w.txt", rows)))
    assert [w.start_frame for w in windows] == [0, 10, 20, 30, 40, 50]
    assert [w.num_agents for w in windows] == [1, 1, 1, 2, 1, 1]
    assert count_items(windows) == 7
    w3 = windows[3]
    assert list(w3.agent_ids) == [1, 2]
    assert w3.obs.shape == (2, OBS_LEN, 2) and w3.fut.shape == (2, PRED_LEN, 2)
    track = read_track(tmp_path / "w.txt")
    np.testing.assert_array_equal(w3.obs[1], track.pos[3:11, 1])
    np.testing.assert_array_equal(w3.fut[1], track.pos[11:23, 1])


def test_gap_breaks_windows(tmp_path):
    rows = [r for r in walkers(1, 30) if r[0] != 150]  # missing grid frame 15
    windows = track_windows(read_track(write_track_file(tmp_path / "g.txt", rows)))
    assert windows == []  # frames 0..14 and 16..29 are each shorter than 20


def test_rows_in_any_order(tmp_path):
    rows = walkers(3, 22, seed=4)
    a = track_windows(read_track(write_track_file(tmp_path / "a.txt", rows)))
    b = track_windows(read_track(write_track_file(tmp_path / "b.txt", rows[::-1])))
    assert len(a) == len(b) == 3
    for wa, wb in zip(a, b, strict=True):
        np.testing.assert_array_equal(wa.obs, wb.obs)


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("0 1 1.0 2.0\n10 1 1.0\n", 2, "4 columns"),
        ("0 1 1.0 2.0\n\n10 1 abc 2.0\n", 3, "non-numeric"),
        ("0 1 1.0 2.0\n10 1 nan 2.0\n", 2, "NaN"),
        ("0 1 1.0 2.0\n10 1 inf 2.0\n", 2, "NaN or infinite"),
        ("0 1 1.0 2.0\n10 1 1.0 2.0\n0 2 3.0 4.0\n10 1 1.5 2.5\n", 4, "duplicated (frame 10, id 1)"),
        ("0 1 1.0 2.0\n10 1 1.0 2.0\n15 1 1.0 2.0\n", None, None),  # step 5: valid
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path, text, line, needle):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    if line is None:
        assert read_track(path).step == 5
        return
    with pytest.raises(MalformedFileError) as err:
        read_track(path)
    assert err.value.line == line and err.value.path == path
    assert str(err.value).startswith(f"{path}:{line}:") and needle in str(err.value)


def test_off_grid_frame_and_empty_file(tmp_path):
    path = tmp_path / "off.txt"
    path.write_text("0 1 1 2\n10 1 1 2\n20 1 1 2\n25.5 1 1 2\n")
    with pytest.raises(MalformedFileError, match=r"off.txt:4: .*grid"):
        read_track(path)
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(MalformedFileError, match="no rows"):
        read_track(empty)
    with pytest.raises(FileNotFoundError):
        load_folder(tmp_path / "nowhere")


def test_rotation_keeps_lengths():
    pts = np.array([[1.0, 0.0], [0.0, 2.0]], np.float32)
    np.testing.assert_allclose(rotate(pts, np.pi / 2), [[0.0, 1.0], [-2.0, 0.0]], atol=1e-6)


@pytest.mark.parametrize(("scene", "items"), [("eth", 364), ("hotel", 1197), ("zara1", 2356)])
def test_protocol_item_counts_on_real_data(data_dir, scene, items):
    windows = load_split(scene, "test", data_dir / "eth_ucy")
    assert count_items(windows) == items
