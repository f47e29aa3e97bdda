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


def _duplicate_name(lines, m):
    i = next(k for k, ln in enumerate(lines) if ln.strip().startswith("JOINT"))
    j = next(k for k, ln in enumerate(lines) if k > i and ln.strip().startswith("JOINT"))
    lines[j] = lines[j].split("JOINT")[0] + "JOINT " + lines[i].split()[1]
    return j + 1


def _seven_channels(lines, m):
    i = next(k for k, ln in enumerate(lines) if "CHANNELS 3" in ln)
    lines[i] = lines[i].replace("CHANNELS 3", "CHANNELS 7")
    return i + 1


def _zero_frame_time(lines, m):
    lines[m + 2] = "Frame Time: 0"
    return m + 3


def _no_frames(lines, m):
    lines[m + 1] = "Frames: 0"
    return m + 2


def _extra_frame(lines, m):
    lines.append(lines[-1])
    return len(lines)


def _repeated_channel(lines, m):
    i = next(k for k, ln in enumerate(lines) if "CHANNELS 3" in ln)
    lines[i] = lines[i].replace("Yrotation", "Zrotation")
    return i + 1


@pytest.mark.parametrize("edit", [_duplicate_name, _seven_channels, _zero_frame_time, _no_frames, _extra_frame,
                                  _repeated_channel])
def test_bvh_fields_out_of_range(good_bvh, edit):
    bad, line = _bvh_case(good_bvh, edit)
    with pytest.raises(MalformedFileError) as err:
        load_motion(bad)
    assert err.value.path == bad and err.value.line == line


def _asf_with(tmp_path, edit):
    lines = SKELETON_08.read_text().splitlines()
    line = edit(lines)
    return _write(tmp_path, "bad.asf", lines), line


def _first(lines, word):
    """The first line of the bone data starting with ``word``."""
    bones = next(i for i, ln in enumerate(lines) if ln.startswith(":bonedata"))
    return next(i for i, ln in enumerate(lines) if i > bones and ln.strip().startswith(word))


def _zero_length(lines):
    i = _first(lines, "length ")
    lines[i] = "     length 0"
    return i + 1


def _zero_direction(lines):
    i = _first(lines, "direction")
    lines[i] = "     direction 0 0 0"
    return i + 1


def _inverted_limit(lines):
    i = _first(lines, "limits")
    lines[i] = "     limits (20.0 -10.0)"
    return i + 1


def _nan_axis(lines):
    i = _first(lines, "axis")
    lines[i] = "     axis nan 0 0 XYZ"
    return i + 1


@pytest.mark.parametrize("edit", [_zero_length, _zero_direction, _inverted_limit, _nan_axis])
def test_asf_fields_out_of_range(tmp_path, edit):
    asf, line = _asf_with(tmp_path, edit)
    with pytest.raises(MalformedFileError) as err:
        load_motion(WALK_AMC, skeleton=asf)
    assert err.value.path == asf and err.value.line == line


def test_asf_duplicate_bone_name(tmp_path):
    lines = SKELETON_08.read_text().splitlines()
    names = [i for i, ln in enumerate(lines) if ln.strip().startswith("name ")]
    lines[names[1]] = lines[names[0]]
    with pytest.raises(MalformedFileError, match="used twice") as err:
        load_motion(WALK_AMC, skeleton=_write(tmp_path, "dup.asf", lines))
    assert err.value.line is not None


def test_amc_frame_numbers_and_repeated_bones(tmp_path):
    lines = _amc_lines()
    second = next(i for i, ln in enumerate(lines) if ln.strip() == "2")
    skipped = list(lines)
    skipped[second] = "3"
    with pytest.raises(MalformedFileError, match="out of sequence") as err:
        load_motion(_write(tmp_path, "skip.amc", skipped), skeleton=SKELETON_08)
    assert err.value.line == second + 1
    twice = list(lines)
    twice[second + 2] = twice[second + 1]
    with pytest.raises(MalformedFileError, match="twice") as err:
        load_motion(_write(tmp_path, "twice.amc", twice), skeleton=SKELETON_08)
    assert err.value.line == second + 3


def test_deepmimic_durations_and_character_fields(tmp_path):
    frame = [0.03] + [0.0] * 43
    frame[4] = 1.0
    zero_dt = [frame, [0.0, *frame[1:]], frame]
    path = tmp_path / "dt.txt"
    path.write_text(json.dumps({"Loop": "none", "Frames": zero_dt}, indent=1))
    with pytest.raises(MalformedFileError, match="frame 1 has duration 0") as err:
        load_motion(path, skeleton=DM_CHARACTER)
    assert err.value.line is not None
    character = json.loads(DM_CHARACTER.read_text())
    character["Skeleton"]["Joints"][2]["AttachY"] = float("nan")
    bad_char = tmp_path / "char.txt"
    bad_char.write_text(json.dumps(character, indent=1))
    good = tmp_path / "good.txt"
    good.write_text(json.dumps({"Loop": "none", "Frames": [frame, frame]}, indent=1))
    with pytest.raises(MalformedFileError, match="non-finite") as err:
        load_motion(good, skeleton=bad_char)
    assert err.value.path == bad_char and err.value.line is not None
    character = json.loads(DM_CHARACTER.read_text())
    character["Skeleton"]["Joints"][3]["Name"] = character["Skeleton"]["Joints"][2]["Name"]
    bad_char.write_text(json.dumps(character, indent=1))
    with pytest.raises(MalformedFileError, match="used twice"):
        load_motion(good, skeleton=bad_char)
