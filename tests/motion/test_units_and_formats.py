"""Unit inference, BVH files with translation channels on every joint, and AMP/ASE poselib .npy files."""

import pickle
from collections import OrderedDict

import numpy as np
import pytest

from anima.errors import MalformedFileError
from anima.motion import load_motion, read_bvh, write_bvh
from anima.motion.amp import read_amp_npy
from anima.motion.units import UNITS, infer_unit


@pytest.mark.parametrize(("height", "unit"), [(1.75, "m"), (175.0, "cm"), (1750.0, "mm"), (67.0, "inch"),
                                              (30.0, "cmu"), (26.0, "cmu"), (1.45, "m"), (210.0, "cm")])
def test_infer_unit_from_standing_height(height, unit):
    assert infer_unit(height) == unit


@pytest.mark.parametrize("unit", sorted(UNITS))
def test_bvh_written_in_any_unit_reads_back_in_meters(walk, tmp_path, unit):
    clip = walk.slice(0, 20)
    path = tmp_path / f"walk_{unit}.bvh"
    write_bvh(path, clip, unit=unit)
    back = read_bvh(path)
    assert back.source.unit == unit and back.source.unit_inferred
    assert np.abs(back.global_positions() - clip.global_positions()).max() < 1e-4
    assert 1.3 < back.source.height_m < 1.9  # joint span: the head joint sits below the crown


def test_unit_override_scales_the_clip(walk, tmp_path):
    path = tmp_path / "walk.bvh"
    write_bvh(path, walk.slice(0, 5), unit="cmu")
    as_cm = load_motion(path, unit="cm")  # a user insisting on centimeters gets a 0.3 m doll
    assert as_cm.source.unit == "cm" and not as_cm.source.unit_inferred
    ratio = UNITS["cm"] / UNITS["cmu"]
    assert np.allclose(as_cm.global_positions(), walk.slice(0, 5).global_positions() * ratio, atol=1e-5)
    with pytest.raises(ValueError, match="unknown unit"):
        load_motion(path, unit="furlong")


SIX_CHANNELS = """HIERARCHY
ROOT hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT knee
  {{
    OFFSET 0 -40 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    JOINT ankle
    {{
      OFFSET 0 -40 0
      CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
      End Site
      {{
        OFFSET 0 0 10
      }}
    }}
  }}
}}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0  {k0} 0 0 0  {a0} 0 0 0
0 90 0 0 0 0  {k1} 0 0 0  {a1} 0 0 0
0 90 0 0 0 0  {k2} 0 0 0  {a2} 0 0 0
"""


def _six(tmp_path, knee, ankle):
    text = SIX_CHANNELS.format(**{f"k{i}": " ".join(map(str, knee[i])) for i in range(3)},
                               **{f"a{i}": " ".join(map(str, ankle[i])) for i in range(3)})
    path = tmp_path / "six.bvh"
    path.write_text(text)
    return read_bvh(path, unit="cm", up="y")


def test_constant_joint_translations_become_offsets(tmp_path):
    knee = [(0, -45, 0)] * 3  # the exporter's convention: the channels hold the joint's position
    ankle = [(0, -42, 0)] * 3
    m = _six(tmp_path, knee, ankle)
    assert np.allclose(m.skeleton.joints[m.skeleton.index("knee")].offset, [0, -0.45, 0])
    assert np.allclose(m.global_positions()[0, 2], [0, 0, 0.9 - 0.45 - 0.42])  # Y up -> Z up
    assert "constant translation" in m.source.notes[0]


def test_all_zero_translation_channels_keep_the_offsets(tmp_path):
    m = _six(tmp_path, [(0, 0, 0)] * 3, [(0, 0, 0)] * 3)
    assert np.allclose(m.global_positions()[0, 2], [0, 0, 0.1])  # 90 cm - 40 - 40
    assert m.source.notes == ("2 non-root joints carry constant translation channels: read as their offsets",)


def test_moving_joint_translation_is_folded_at_its_mean_and_reported(tmp_path):
    knee = [(0, -40, 0), (0, -44, 0), (0, -48, 0)]  # a stretching thigh
    m = _six(tmp_path, knee, [(0, -40, 0)] * 3)
    assert np.allclose(m.skeleton.joints[m.skeleton.index("knee")].offset, [0, -0.44, 0])
    note = next(n for n in m.source.notes if "animate translation" in n)
    assert "knee" in note and "4.00 cm" in note


# --------------------------------------------------------------------------------------------- AMP .npy
def _poselib(rotation_xyzw, root, offsets, parents, names, fps=30.0, is_local=True):
    """A poselib SkeletonMotion state dict with the real files' nesting."""
    arr = lambda a, dtype="float32": {"arr": np.asarray(a, dtype=dtype), "context": {"dtype": dtype}}  # noqa: E731
    tree = OrderedDict(node_names=list(names), parent_indices=arr(parents, "int64"), local_translation=arr(offsets))
    state = OrderedDict(rotation=arr(rotation_xyzw), root_translation=arr(root), skeleton_tree=tree,
                        is_local=is_local, fps=fps, __name__="SkeletonMotion")
    return state


def _save(path, state):
    np.save(path, np.array(state, dtype=object), allow_pickle=True)
    return path


CHAIN = dict(offsets=[[0, 0, 0], [0, 0, -0.45], [0, 0, -0.45]], parents=[-1, 0, 1], names=["pelvis", "shin", "foot"])


def test_amp_npy_local_rotations_xyzw(tmp_path):
    quarter_x = [np.sin(np.pi / 4), 0, 0, np.cos(np.pi / 4)]  # 90 deg about +X, in x y z w
    rot = np.array([[[0, 0, 0, 1], quarter_x, [0, 0, 0, 1]]] * 2)
    path = _save(tmp_path / "chain.npy", _poselib(rot, [[0, 0, 1.0]] * 2, **CHAIN))
    m = read_amp_npy(path, unit="m")
    pos = m.global_positions()[0]
    assert np.allclose(pos[1], [0, 0, 0.55])  # shin joint hangs 0.45 below the pelvis
    assert np.allclose(pos[2], [0, 0.45, 0.55])  # the shin turned 90 deg about X points its bone along +Y
    assert m.fps == 30 and m.skeleton.joints[1].dof_axes == "zyx"


def test_amp_npy_global_rotations_match_local(tmp_path):
    rng = np.random.default_rng(0)
    local = rng.normal(size=(4, 3, 4))
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    from anima.motion.rotations import quat_mul

    wxyz = local[..., [3, 0, 1, 2]]
    glob = wxyz.copy()
    for i, p in enumerate(CHAIN["parents"]):
        if p >= 0:
            glob[:, i] = quat_mul(glob[:, p], wxyz[:, i])
    a = read_amp_npy(_save(tmp_path / "local.npy", _poselib(local, [[0, 0, 1.0]] * 4, **CHAIN)), unit="m")
    b = read_amp_npy(_save(tmp_path / "global.npy", _poselib(glob[..., [1, 2, 3, 0]], [[0, 0, 1.0]] * 4,
                                                              is_local=False, **CHAIN)), unit="m")
    assert np.allclose(a.global_positions(), b.global_positions(), atol=1e-5)


def test_amp_npy_refuses_code_and_bad_numbers(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    path = tmp_path / "evil.npy"
    with path.open("wb") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "|O", "fortran_order": False, "shape": ()})
        pickle.dump(Evil(), f)
    with pytest.raises(MalformedFileError, match="refusing"):
        load_motion(path)
    state = _poselib(np.tile([0, 0, 0, 1.0], (2, 3, 1)), [[0, 0, np.nan]] * 2, **CHAIN)
    with pytest.raises(MalformedFileError, match="root_translation"):
        load_motion(_save(tmp_path / "nan.npy", state))
    state = _poselib(np.tile([0, 0, 0, 1.0], (2, 3, 1)), [[0, 0, 1]] * 2, **{**CHAIN, "names": ["a", "b", "a"]})
    with pytest.raises(MalformedFileError, match="used twice"):
        load_motion(_save(tmp_path / "dup.npy", state))
    state = _poselib(np.tile([0, 0, 0, 1.0], (2, 3, 1)), [[0, 0, 1]] * 2, **{**CHAIN, "parents": [-1, 2, 0]})
    with pytest.raises(MalformedFileError, match="parent"):
        load_motion(_save(tmp_path / "order.npy", state))


def test_real_amp_motions(data_dir):
    folder = data_dir / "mocap" / "amp_isaacgymenvs"
    walk = load_motion(folder / "amp_motions" / "amp_humanoid_walk.npy")
    assert (walk.num_frames, walk.fps, walk.skeleton.num_joints) == (154, 60, 15)
    assert walk.source.unit == "m" and 1.2 < walk.source.height_m < 1.9
    feet = [walk.skeleton.index("left_foot"), walk.skeleton.index("right_foot")]
    assert walk.global_positions()[:, feet, 2].min() < 0.1  # Z up, on the ground
    cmu = load_motion(folder / "tposes" / "cmu_tpose.npy")  # poselib's CMU skeleton is in CMU units
    assert cmu.source.unit == "cmu" and cmu.skeleton.names[:3] == ["Hips", "LHipJoint", "LeftUpLeg"]
