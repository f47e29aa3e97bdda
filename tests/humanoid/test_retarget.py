"""Retargeting: exact cases, bone directions on every rig family, failures that name joints, joint maps."""

import re
from dataclasses import replace

import numpy as np
import pytest

from anima.cli import main
from anima.errors import MalformedFileError
from anima.humanoid import (
    RetargetError,
    bone_direction_cosines,
    ground,
    humanoid_skeleton,
    joint_map_between,
    load_preset,
    read_map_file,
    retarget,
)
from anima.humanoid.joint_map import match_names, match_roles
from anima.humanoid.report import clips_under
from anima.motion import Joint, Skeleton, load_motion, write_bvh
from tests.sweep import clip_sweep

CMU_BVH_NAMES = {
    "root": "Hips", "lowerback": "LowerBack", "upperback": "Spine", "thorax": "Spine1", "lowerneck": "Neck",
    "upperneck": "Neck1", "head": "Head",
    **{f"{s}{a}": f"{side}{b}" for s, side in (("l", "Left"), ("r", "Right")) for a, b in (
        ("femur", "UpLeg"), ("tibia", "Leg"), ("foot", "Foot"), ("toes", "ToeBase"), ("clavicle", "Shoulder"),
        ("humerus", "Arm"), ("radius", "ForeArm"), ("wrist", "Hand"), ("hand", "FingerBase"),
        ("fingers", "HandIndex1"))},
    "lhipjoint": "LHipJoint", "rhipjoint": "RHipJoint", "lthumb": "LThumb", "rthumb": "RThumb",
}  # fmt: skip


def _renamed(motion, names):
    joints = tuple(replace(j, name=names.get(j.name, j.name)) for j in motion.skeleton.joints)
    return replace(motion, skeleton=Skeleton(joints, name="renamed"))


@pytest.fixture(scope="module")
def cmu_bvh(walk, tmp_path_factory):
    """The walk as the common CMU BVH release has it: CMU joint names, CMU units, no rest rotations."""
    path = tmp_path_factory.mktemp("bvh") / "02_01_cmu.bvh"
    write_bvh(path, _renamed(walk.slice(0, 120), CMU_BVH_NAMES), unit="cmu")
    return path


def _directions(motion, target_name="cmu08"):
    target = load_preset(target_name)
    mapping = joint_map_between(motion.skeleton, target)[0]
    return bone_direction_cosines(motion, retarget(motion, target), mapping)


def test_same_skeleton_is_exact(walk):
    assert retarget(walk, walk.skeleton) is walk


def test_cmu_asf_clip_onto_cmu08_keeps_todays_angles(walk):
    target = load_preset("cmu08")
    moved = retarget(walk, target)
    by_name = [walk.skeleton.dof_names.index(n) for n in target.dof_names]
    assert np.array_equal(moved.angles, walk.angles[:, by_name])  # what the agile training was tuned on
    assert np.array_equal(moved.root_quat, walk.root_quat)
    assert np.array_equal(moved.root_pos[:, :2], walk.root_pos[:, :2])


def test_retarget_onto_scaled_skeleton_scales_everything(walk):
    small = walk.skeleton.scaled(0.9)
    moved = retarget(walk, small)
    assert np.allclose(moved.global_positions(), 0.9 * walk.global_positions(), atol=1e-9)


def test_cmu_bvh_clip_follows_the_source_bones(cmu_bvh):
    clip = load_motion(cmu_bvh)
    assert clip.source.unit == "cmu"  # 0.056444 m per unit inferred from a ~25 unit tall skeleton
    cosines = _directions(clip)
    assert len(cosines) >= 12
    assert np.mean(list(cosines.values())) > 0.995 and min(cosines.values()) > 0.97, cosines


def test_retargeted_walk_keeps_its_feet_on_the_ground(cmu_bvh):
    clip = load_motion(cmu_bvh)
    moved = retarget(clip, load_preset("deepmimic"))  # onto a shorter rig with other rest poses and hinges
    feet = [moved.skeleton.index("left_ankle"), moved.skeleton.index("right_ankle")]
    ankle_height = moved.global_positions()[:, feet, 2]
    src_feet = [clip.skeleton.index("LeftFoot"), clip.skeleton.index("RightFoot")]
    ratio = np.ptp(moved.global_positions()[..., 2]) / np.ptp(clip.global_positions()[..., 2])
    assert 0.5 < ratio < 1.2
    # each stance phase touches down: the lowest ankle each frame stays near the source's, scaled
    src_low = clip.global_positions()[:, src_feet, 2].min(axis=1) * ratio
    assert np.abs(ankle_height.min(axis=1) - src_low).max() < 0.05


@pytest.mark.parametrize("clip", [
    "cmu_amc_large/subjects/35/35_01.amc",  # another subject's own ASF
    "cmu_bvh_iclone/subjects/002/002_01.bvh",  # iClone CC_Base, 100 joints, legs forward at zero pose
    "deepmimic/motions/humanoid3d_walk.txt",  # spherical joints, no clavicles, Y up
    "amp_isaacgymenvs/amp_motions/amp_humanoid_walk.npy",  # AMP humanoid, leaves without end points
])  # fmt: skip
def test_shared_clips_follow_the_source_bones(data_dir, clip):
    motion = load_motion(data_dir / "mocap" / clip).slice(0, 60)
    cosines = _directions(motion)
    assert np.mean(list(cosines.values())) > 0.98 and min(cosines.values()) > 0.9, cosines


def test_a_skeleton_missing_a_leg_raises_naming_it(cmu_bvh):
    clip = load_motion(cmu_bvh)
    left_leg = {"LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"}
    keep = [n for n in clip.skeleton.names if n not in left_leg]
    one_legged = clip.skeleton.subset(keep)
    columns = [clip.skeleton.dof_names.index(n) for n in one_legged.dof_names]
    clip = replace(clip, skeleton=one_legged, angles=clip.angles[:, columns])
    with pytest.raises(RetargetError, match=r"lfemur.*ltibia.*lfoot"):
        retarget(clip, load_preset("cmu08"))


def _tree(spec):
    """A skeleton from (name, parent name) pairs with 10 cm bones pointing down, three hinges each."""
    names = [n for n, _ in spec]
    joints = [Joint(n, names.index(p) if p else -1, np.array([0.0, 0.0, -0.1 if p else 0.0]),
                    np.array([1.0, 0, 0, 0]), "zyx" if p else "", np.tile([-3.0, 3.0], (3 if p else 0, 1)))
              for n, p in spec]
    return Skeleton(tuple(joints))


def _rig(style):
    side = {"suffix": lambda s, part: f"{part}_{s.lower()}", "bip": lambda s, part: f"Bip01 {s} {part}"}[style]
    spec = [("Pelvis", None), ("Spine", "Pelvis"), ("Chest", "Spine"), ("Neck", "Chest"), ("Head", "Neck")]
    for s in ("L", "R"):
        spec += [(side(s, "Thigh"), "Pelvis"), (side(s, "Calf"), side(s, "Thigh")), (side(s, "Foot"), side(s, "Calf")),
                 (side(s, "Toe0"), side(s, "Foot")), (side(s, "Clavicle"), "Chest"),
                 (side(s, "UpperArm"), side(s, "Clavicle")), (side(s, "Forearm"), side(s, "UpperArm")),
                 (side(s, "ForeTwist"), side(s, "Forearm")), (side(s, "Hand"), side(s, "Forearm"))]
    return _tree(spec)


@pytest.mark.parametrize("style", ["suffix", "bip"])
def test_name_matcher_on_other_studios_names(style):
    roles = match_names(_rig(style)).roles
    name = {"suffix": lambda s, p: f"{p}_{s.lower()}", "bip": lambda s, p: f"Bip01 {s} {p}"}[style]
    assert roles["l_hip"] == name("L", "Thigh") and roles["r_knee"] == name("R", "Calf")
    assert roles["l_clavicle"] == name("L", "Clavicle") and roles["l_shoulder"] == name("L", "UpperArm")
    assert roles["r_wrist"] == name("R", "Hand")  # the twist bone never matches
    assert roles["pelvis"] == "Pelvis" and roles["chest"] == "Chest" and roles["head"] == "Head"


def test_hierarchy_settles_shoulder_and_hip_names():
    spec = [("Hips", None), ("Spine", "Hips"), ("Neck", "Spine"), ("Head", "Neck")]
    for s in ("Left", "Right"):
        spec += [(f"{s[0]}HipJoint", "Hips"), (f"{s}UpLeg", f"{s[0]}HipJoint"), (f"{s}Leg", f"{s}UpLeg"),
                 (f"{s}Foot", f"{s}Leg"), (f"{s}Shoulder", "Spine"), (f"{s}Arm", f"{s}Shoulder"),
                 (f"{s}ForeArm", f"{s}Arm"), (f"{s}Hand", f"{s}ForeArm")]
    roles = match_names(_tree(spec)).roles
    assert roles["l_hip"] == "LeftUpLeg"  # not LHipJoint above it
    assert roles["l_clavicle"] == "LeftShoulder" and roles["l_shoulder"] == "LeftArm"
    no_collar = [(n, p) for n, p in spec if "Shoulder" not in n]
    no_collar = [(n, "Spine" if p and "Shoulder" in p else p) for n, p in no_collar]
    renamed = [(n.replace("Arm", "Shoulder") if n.endswith("Arm") and "Fore" not in n else n,
                p.replace("Arm", "Shoulder") if p and p.endswith("Arm") and "Fore" not in p else p)
               for n, p in no_collar]  # DeepMimic-style: "Shoulder" is the upper arm
    roles = match_names(_tree(renamed)).roles
    assert roles["l_shoulder"] == "LeftShoulder" and "l_clavicle" not in roles


def test_rig_tables_recognise_the_shared_rigs(data_dir):
    mocap = data_dir / "mocap"
    assert match_roles(load_motion(mocap / "cmu_bvh_iclone/subjects/002/002_01.bvh").skeleton).method == "rig:iclone"
    assert match_roles(load_preset("deepmimic")).method == "rig:deepmimic"
    assert match_roles(load_motion(mocap / "amp_isaacgymenvs/tposes/cmu_tpose.npy").skeleton).method == "rig:cmu-bvh"
    mixamo = _renamed(load_motion(mocap / "amp_isaacgymenvs/tposes/cmu_tpose.npy"),
                      {"LowerBack": "Spine", "Spine": "Spine1", "Spine1": "Spine2"})
    prefixed = Skeleton(tuple(replace(j, name=f"mixamorig:{j.name}") for j in mixamo.skeleton.joints))
    assert match_roles(prefixed).method == "rig:mixamo"


def test_user_map_file_for_names_nothing_matches(cmu_bvh, tmp_path):
    clip = load_motion(cmu_bvh)
    opaque = {n: f"bone{i:02d}" for i, n in enumerate(clip.skeleton.names)}
    clip = _renamed(clip, opaque)
    with pytest.raises(RetargetError, match="cannot map target joints"):
        retarget(clip, load_preset("cmu08"))
    target = load_preset("cmu08")
    asf_to_bvh = {a: b for a, b in CMU_BVH_NAMES.items() if a in target.names}
    path = tmp_path / "map.yaml"
    path.write_text("".join(f"{t}: {opaque[s]}\n" for t, s in asf_to_bvh.items()))
    mapping = read_map_file(path)
    cosines = bone_direction_cosines(clip, retarget(clip, target, mapping), mapping)
    assert np.mean(list(cosines.values())) > 0.995
    bad = tmp_path / "bad.yaml"
    bad.write_text("lfemur: bone07\nltibia: [1, 2]\n")
    with pytest.raises(MalformedFileError, match=r"bad\.yaml:2"):
        read_map_file(bad)


def test_humanoid_skeleton_auto(walk, cmu_bvh):
    assert humanoid_skeleton("auto", walk).names == load_preset("cmu08").names  # CMU ASF -> thesis humanoid
    clip = load_motion(cmu_bvh)
    assert humanoid_skeleton("auto", clip) is clip.skeleton  # anything else plays on its own skeleton
    assert humanoid_skeleton("deepmimic", clip).names == load_preset("deepmimic").names


def test_info_prints_unit_height_and_joint_map(cmu_bvh, capsys):
    assert main(["info", str(cmu_bvh), "--humanoid", "cmu08"]) == 0
    out = capsys.readouterr().out
    assert "unit: cmu (inferred from the standing height)" in out
    assert "rig:cmu-bvh" in out and "lfemur" in out and "<- LeftUpLeg" in out
    assert re.search(r"mean cosine (1\.0000|0\.99)", out)


def test_ground_puts_lowest_joint_at_clearance(walk):
    g = ground(walk, clearance=0.02)
    assert np.isclose(g.global_positions()[..., 2].min(), 0.02)


@pytest.mark.slow
def test_every_shared_humanoid_clip_retargets_onto_cmu08(data_dir):
    # CMU ASF clips keep today's angles, so the rotations cmu08 locks (lowerback, thorax, head) are lost there:
    # python -m anima.humanoid.report measured clip means >= 0.886 on them, >= 0.985 on every other rig
    target = load_preset("cmu08")
    clips = clips_under(data_dir / "mocap")
    assert len(clips) >= 270
    clip_means = {}
    for path in clip_sweep(clips):
        motion = load_motion(path)
        moved = retarget(motion, target)
        cosines = bone_direction_cosines(motion, moved, joint_map_between(motion.skeleton, target)[0])
        clip_means[path.name] = float(np.mean(list(cosines.values())))
        assert np.all(np.isfinite(moved.angles)), path
    worst = sorted(clip_means.items(), key=lambda kv: kv[1])[:5]
    assert worst[0][1] > 0.85, worst
