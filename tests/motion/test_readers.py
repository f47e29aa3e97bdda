"""Readers on shipped clips, on every clip of the shared data, and BVH round trips."""

import json

import numpy as np
import pytest

from anima.motion import load_motion, read_bvh, write_bvh
from anima.motion.asf_amc import CMU_TO_METERS, read_asf
from anima.motion.deepmimic import read_deepmimic
from anima.paths import ASSETS, MOCAP_ASSETS
from tests.sweep import clip_sweep


def test_shipped_walk_facts(walk):
    assert walk.num_frames == 343
    assert walk.fps == 120
    assert walk.skeleton.num_joints == 31
    pos = walk.global_positions()
    head, foot = walk.skeleton.index("head"), walk.skeleton.index("lfoot")
    assert np.all(pos[:, head, 2] > pos[:, foot, 2] + 1.0)  # Z up, standing person
    assert 1.2 < pos[:, head, 2].mean() < 1.8  # meters


def test_asf_lengths_in_meters():
    skel = read_asf(MOCAP_ASSETS / "08.asf")
    femur = skel.joints[skel.index("ltibia")]  # offset of the knee = femur bone
    assert np.linalg.norm(femur.offset) == pytest.approx(6.79288 * CMU_TO_METERS, rel=1e-6)
    assert skel.joints[skel.index("lfemur")].dof_axes == "zyx"  # dof rx ry rz -> hinges outermost z


def test_bvh_round_trip_keeps_global_positions(walk, tmp_path):
    path = tmp_path / "walk.bvh"
    clip = walk.slice(0, 40)
    write_bvh(path, clip)
    back = read_bvh(path, unit="cm", up="y")
    assert back.num_frames == 40 and back.fps == pytest.approx(120)
    assert np.abs(back.global_positions() - clip.global_positions()).max() < 1e-5


def test_bvh_any_channel_order(tmp_path):
    text = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Zrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
0 90 0 0 0 0 0 90 0
"""
    path = tmp_path / "two.bvh"
    path.write_text(text)
    m = read_bvh(path, unit="cm", up="y")
    assert m.skeleton.joints[1].dof_axes == "yxz" and m.fps == 30
    pos = m.global_positions()
    # frame 1: knee bent 90 deg about X: the 40 cm child bone hangs from the knee rotated about X
    assert np.allclose(pos[0, 1], [0, 0, 0.5], atol=1e-6)  # Y up 90 cm -> Z up 0.9 m, minus 40 cm
    assert pos[1, 1][2] == pytest.approx(0.5)


def test_deepmimic_synthetic_clip(tmp_path):
    character = json.loads((ASSETS / "characters" / "deepmimic_humanoid3d.txt").read_text())
    frame = [0.05, 0.0, 0.9, 0.0, 1.0, 0.0, 0.0, 0.0]  # dt, root pos (Y up), root quat
    for joint in character["Skeleton"]["Joints"][1:]:  # columns follow the file's joint order
        frame += {"spherical": [1.0, 0.0, 0.0, 0.0], "revolute": [0.0]}.get(joint["Type"], [])
    path = tmp_path / "stand.txt"
    path.write_text(json.dumps({"Loop": "wrap", "Frames": [frame, frame, frame]}))
    m = read_deepmimic(path, ASSETS / "characters" / "deepmimic_humanoid3d.txt")
    assert m.num_frames == 3 and m.fps == 20 and m.cyclic
    assert np.allclose(m.angles, 0.0)
    assert m.root_pos[0, 2] == pytest.approx(0.9)  # Y up 0.9 -> Z up


def _all_clips(root):
    mocap = root / "mocap"
    clips = sorted(mocap.rglob("*.amc")) + sorted(mocap.rglob("*.bvh"))
    clips += sorted((mocap / "deepmimic" / "motions").glob("*.txt"))
    clips += sorted((mocap / "amp_isaacgymenvs" / "amp_motions").glob("*.npy"))
    return clips


@pytest.mark.slow
def test_every_shared_clip_parses(data_dir):
    clips = _all_clips(data_dir)
    assert len(clips) >= 86
    for path in clip_sweep(clips):
        m = load_motion(path)
        assert m.num_frames > 1, path
        assert np.all(np.isfinite(m.global_positions())), path


def test_real_formats_parse(data_dir):
    mocap = data_dir / "mocap"
    amc = load_motion(mocap / "cmu_rfc" / "amc" / "05_06.amc")
    assert (amc.num_frames, amc.fps) == (885, 120)
    assert load_motion(mocap / "cmu_rfc" / "amc" / "88_01.amc").fps == 60  # subjects 87-89 at 60 Hz
    bvh = load_motion(mocap / "cmu_bvh_iclone" / "subjects" / "002" / "002_01.bvh")
    assert bvh.fps == 60 and bvh.skeleton.num_joints == 101
    head = bvh.skeleton.index("CC_Base_Head")
    assert 1.4 < bvh.global_positions()[:, head, 2].mean() < 1.9  # cm, Z up inferred
    dm = load_motion(mocap / "deepmimic" / "motions" / "humanoid3d_walk.txt")
    assert dm.fps == 30 and dm.cyclic
    roll = load_motion(mocap / "deepmimic" / "motions" / "humanoid3d_roll.txt")  # mixed frame durations
    assert roll.fps == 60
