"""The motion library: sources (lists, folders, globs), the content-hash cache, broken clips."""

import numpy as np
import pytest

import anima.track.library as library_module
from anima.track.library import LibraryError, clip_paths, load_library


def test_list_files_name_clips_relative_to_themselves(clip_dir, tmp_path):
    lists = tmp_path / "splits"
    lists.mkdir()
    (lists / "train.txt").write_text("# training clips\n../clips/walk_b.amc\n\n../clips/walk_a.amc  # the walk\n")
    assert clip_paths([str(lists / "train.txt")]) == [clip_dir / "walk_b.amc", clip_dir / "walk_a.amc"]
    assert clip_paths([str(clip_dir)]) == [clip_dir / "walk_a.amc", clip_dir / "walk_b.amc"]  # the ASF is no clip
    assert clip_paths([str(clip_dir / "*_b.amc")]) == [clip_dir / "walk_b.amc"]
    (lists / "bad.txt").write_text("../clips/walk_a.amc\n../clips/missing.amc\n")
    with pytest.raises(ValueError, match=r"bad.txt:2: no such clip"):
        clip_paths([str(lists / "bad.txt")])


def test_clips_are_retargeted_resampled_and_served_from_the_cache(clip_dir, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = load_library([str(clip_dir)], cache_dir=cache)
    assert first.names == ["walk_a", "walk_b"] and first.cache_hits == 0
    assert all(m.fps == 30.0 and m.skeleton.num_dofs == 32 for m in first.motions)  # cmu08, 30 Hz
    assert first.motions[0].num_frames == 23  # 90 frames at 120 Hz span 89/120 s -> 23 frames at 30 Hz

    def no_parsing(*args, **kwargs):
        raise AssertionError("a cached clip was parsed again")

    monkeypatch.setattr(library_module, "load_motion", no_parsing)
    second = load_library([str(clip_dir)], cache_dir=cache)
    assert second.cache_hits == 2
    for a, b in zip(first.motions, second.motions, strict=True):
        assert np.array_equal(a.angles, b.angles) and np.array_equal(a.root_pos, b.root_pos)
    monkeypatch.undo()
    edited = clip_dir / "walk_b.amc"
    edited.write_text(edited.read_text().replace("root ", "root 1", 1))  # a changed file is a new key
    third = load_library([str(clip_dir)], cache_dir=cache)
    assert third.cache_hits == 1
    assert not np.allclose(third.motions[1].root_pos, second.motions[1].root_pos)


def test_a_broken_clip_is_skipped_with_a_warning_and_counted_unless_strict(clip_dir, tmp_path):
    (clip_dir / "broken.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 zero\n")
    warnings = []
    lib = load_library([str(clip_dir)], cache_dir=tmp_path / "cache", warn=warnings.append)
    assert lib.names == ["walk_a", "walk_b"] and len(lib.skipped) == 1
    assert len(warnings) == 1 and "broken.amc" in warnings[0] and "\n" not in warnings[0]
    with pytest.raises(LibraryError, match=r"broken\.amc"):
        load_library([str(clip_dir)], cache_dir=tmp_path / "cache", strict=True)


def test_a_skeleton_the_maps_cannot_retarget_names_the_missing_joints(tmp_path):
    retarget = pytest.importorskip("anima.humanoid.retarget")
    if not hasattr(retarget, "RetargetError"):
        pytest.skip("the name-map retargeter is not in this checkout yet")
    bvh = tmp_path / "stub.bvh"
    bvh.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
                   "Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation "
                   "Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 3\n"
                   "Frame Time: 0.0333333\n" + "0 90 0 0 0 0 0 0 0\n" * 3)
    with pytest.raises(LibraryError, match=r"cannot map target joints \[.+\]"):
        load_library([str(bvh)], cache_dir=tmp_path / "cache", strict=True)
