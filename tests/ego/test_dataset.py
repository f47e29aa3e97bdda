"""Rendered takes: schema, determinism for a seed, atomic save/load, the 80/20 cut, clear errors."""

from pathlib import Path

import numpy as np
import pytest

from anima.ego.config import RenderConfig
from anima.ego.dataset import (
    ARRAY_KEYS,
    FORMAT,
    cut,
    load_folder,
    load_sequence,
    plan_takes,
    render_take,
    save_sequence,
)
from anima.errors import ConfigError, MalformedFileError


def test_take_schema(tiny_take):
    t = len(tiny_take["qpos"])
    assert t == 5  # two 3-frame pieces, one blended frame
    assert tiny_take["frames"].shape == (t, 64, 64, 3) and tiny_take["frames"].dtype == np.uint8
    assert tiny_take["flow"].shape == (t, 64, 64, 2) and tiny_take["flow"].dtype == np.float16
    assert tiny_take["qpos"].shape == (t, 39) and tiny_take["qvel"].shape == (t, 38)
    assert tiny_take["clip_starts"].tolist() == [0, 2]
    assert str(tiny_take["format"]) == FORMAT and float(tiny_take["fps"]) == 30.0
    assert not tiny_take["flow"][0].any() and np.abs(tiny_take["flow"][1:]).max() > 0.1
    # the camera rides on the head: its height follows the head's, a few cm above
    assert np.all(np.abs(tiny_take["camera_pos"][:, 2] - tiny_take["head_pos"][:, 2]) < 0.15)


def test_same_seed_same_arrays_other_seed_other_scene(walk_qpos, tiny_take):
    cfg = RenderConfig(blend=1, boxes=2, walls=1, preview=False)
    again, _ = render_take("02_00", [walk_qpos[40:43], walk_qpos[10:13]], ["02_01a", "02_01b"], cfg, seed=3)
    for key in ARRAY_KEYS:
        assert np.array_equal(again[key], tiny_take[key]), key
    other, _ = render_take("02_00", [walk_qpos[40:43], walk_qpos[10:13]], ["02_01a", "02_01b"], cfg, seed=4)
    assert np.array_equal(other["qpos"], tiny_take["qpos"])
    assert not np.array_equal(other["frames"], tiny_take["frames"])  # props moved


def test_save_load_roundtrip_and_bad_files(tmp_path: Path, tiny_take):
    save_sequence(tmp_path / "02_00.npz", tiny_take)
    assert [p.name for p in tmp_path.iterdir()] == ["02_00.npz"]  # no temp file left behind
    seqs = load_folder(tmp_path)
    assert seqs[0].name == "02_00" and seqs[0].num_frames == 5
    assert np.array_equal(seqs[0]["flow"], tiny_take["flow"])
    np.savez(tmp_path / "bad.npz", qpos=np.zeros((3, 39)))
    with pytest.raises(MalformedFileError, match=r"bad\.npz.*missing frames"):
        load_sequence(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(MalformedFileError, match=r"junk\.npz"):
        load_sequence(tmp_path / "junk.npz")
    with pytest.raises(FileNotFoundError, match="ego render"):
        load_folder(tmp_path / "empty")


def test_cut_keeps_every_frame_once(tiny_take):
    head, tail = cut(tiny_take, 4)
    assert len(head["qpos"]) == 4 and len(tail["flow"]) == 1
    assert np.array_equal(np.concatenate([head["frames"], tail["frames"]]), tiny_take["frames"])
    assert head["clip_starts"].tolist() == [0, 2] and tail["clip_starts"].tolist() == [0, 0]


def test_takes_group_clips_by_subject_and_respect_max_clips():
    paths = [Path(f"/x/{s}/{s}_{t:02d}.amc") for s in ("07", "16") for t in range(1, 6)]
    takes = plan_takes(paths, RenderConfig(chain=2), seed=0)
    assert [name for name, _ in takes] == ["07_00", "07_01", "07_02", "16_00", "16_01", "16_02"]
    assert all(len({p.parent.name for p in clips}) == 1 for _, clips in takes)
    assert sorted(p for _, clips in takes for p in clips) == sorted(paths)
    few = plan_takes(paths, RenderConfig(chain=2, max_clips=3), seed=0)
    assert sum(len(c) for _, c in few) == 3
    assert plan_takes(paths, RenderConfig(chain=2), seed=0) == takes  # deterministic for a seed
    with pytest.raises(ConfigError, match="64 to 128"):
        RenderConfig(size=32)
