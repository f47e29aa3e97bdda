"""A corpus of broken files made from good ones: each must raise MalformedFileError naming file and line."""

import json

import pytest

from anima.errors import MalformedFileError
from anima.motion import load_motion, write_bvh
from anima.paths import ASSETS
from tests.motion.conftest import SKELETON_08, WALK_AMC

DM_CHARACTER = ASSETS / "characters" / "deepmimic_humanoid3d.txt"


def _amc_lines():
    return WALK_AMC.read_text().splitlines()


def _write(tmp_path, name, lines):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _amc_cases(tmp_path):
    lines = _amc_lines()
    first_frame = next(i for i, ln in enumerate(lines) if ln.strip() == "1")
    cut = lines[: first_frame + 40]  # frame 2 cut after a few bones
    nan = list(lines)
    nan[first_frame + 3] = "lowerback nan 0 0"
    unknown = list(lines)
    unknown[first_frame + 3] = "tail 1 2 3"
    count = list(lines)
    count[first_frame + 3] = "lowerback 1 2"
    return {
        "cut mid-frame": (_write(tmp_path, "cut.amc", cut), None),
        "NaN": (_write(tmp_path, "nan.amc", nan), first_frame + 4),
        "unknown joint": (_write(tmp_path, "unknown.amc", unknown), first_frame + 4),
        "wrong value count": (_write(tmp_path, "count.amc", count), first_frame + 4),
    }


@pytest.mark.parametrize("case", ["cut mid-frame", "NaN", "unknown joint", "wrong value count"])
def test_broken_amc(tmp_path, case):
    path, line = _amc_cases(tmp_path)[case]
    with pytest.raises(MalformedFileError) as err:
        load_motion(path, skeleton=SKELETON_08)
    assert err.value.path == path and err.value.line is not None
    if line is not None:
        assert err.value.line == line
    assert str(path) in str(err.value)


def test_broken_asf(tmp_path):
    lines = SKELETON_08.read_text().splitlines()
    cut = lines[: len(lines) // 2]
    path = _write(tmp_path, "cut.asf", cut)
    amc = _write(tmp_path, "walk.amc", _amc_lines())
    with pytest.raises(MalformedFileError) as err:
        load_motion(amc, skeleton=path)
    assert err.value.path == path


@pytest.fixture
def good_bvh(tmp_path, walk):
    path = tmp_path / "good.bvh"
    write_bvh(path, walk.slice(0, 10))
    return path


def _bvh_case(good_bvh, edit):
    lines = good_bvh.read_text().splitlines()
    motion_at = lines.index("MOTION")
    line_no = edit(lines, motion_at)
    bad = good_bvh.with_name("bad.bvh")
    bad.write_text("\n".join(lines) + "\n")
    return bad, line_no


def _cut_mid_frame(lines, m):
    del lines[m + 8 :]
    lines[-1] = " ".join(lines[-1].split()[:20])
    return len(lines)


def _wrong_channels(lines, m):
    lines[m + 5] += " 1.0"
    return m + 6


def _nan(lines, m):
    vals = lines[m + 4].split()
    vals[7] = "nan"
    lines[m + 4] = " ".join(vals)
    return m + 5


def _unknown_channel(lines, m):
    i = next(k for k, ln in enumerate(lines) if "CHANNELS 3" in ln)
    lines[i] = lines[i].replace("Xrotation", "Wrotation")
    return i + 1


@pytest.mark.parametrize("edit", [_cut_mid_frame, _wrong_channels, _nan, _unknown_channel])
def test_broken_bvh(good_bvh, edit):
    bad, line = _bvh_case(good_bvh, edit)
    with pytest.raises(MalformedFileError) as err:
        load_motion(bad)
    assert err.value.path == bad and err.value.line == line


def test_broken_deepmimic(tmp_path):
    frame = [0.03] + [0.0] * 43
    frame[4] = 1.0
    good = {"Loop": "wrap", "Frames": [frame, frame]}
    short = json.loads(json.dumps(good))
    short["Frames"][1] = frame[:30]
    path = tmp_path / "short.txt"
    path.write_text(json.dumps(short, indent=1))
    with pytest.raises(MalformedFileError) as err:
        load_motion(path, skeleton=DM_CHARACTER)
    assert err.value.line is not None and "frame 1" in str(err.value)
    trunc = tmp_path / "trunc.txt"
    trunc.write_text(json.dumps(good, indent=1)[:-40])
    with pytest.raises(MalformedFileError) as err:
        load_motion(trunc, skeleton=DM_CHARACTER)
    assert err.value.line is not None
    nan = tmp_path / "nan.txt"
    nan.write_text(json.dumps(good).replace("0.03", "NaN", 1))
    with pytest.raises(MalformedFileError):
        load_motion(nan, skeleton=DM_CHARACTER)


def test_unknown_extension(tmp_path):
    path = tmp_path / "clip.fbx"
    path.write_bytes(b"\0")
    with pytest.raises(MalformedFileError):
        load_motion(path)
