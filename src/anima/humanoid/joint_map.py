"""Which joint of one humanoid skeleton is which joint of another: built-in rig tables, a name matcher,
and user map files.

Joints are matched through body-part *roles* (``pelvis``, ``spine``, ``chest``, ``neck``, ``head``, and per
side ``l_hip``, ``l_knee``, ``l_ankle``, ``l_toe``, ``l_clavicle``, ``l_shoulder``, ``l_elbow``,
``l_wrist``, ...). A role names where a joint sits: ``l_hip`` is the joint at the hip (CMU ASF ``lfemur``,
CMU BVH ``LeftUpLeg``, iClone ``CC_Base_L_Thigh``). Each skeleton gets its roles from

1. a built-in table, when the skeleton holds most of a known rig's names (CMU ASF, CMU BVH, iClone
   CC_Base, Mixamo, DeepMimic, the AMP humanoid); else
2. the name matcher: names are split into words (``LeftUpLeg`` -> left up leg, ``CC_Base_L_Thigh`` ->
   cc base l thigh, ``lfemur`` -> l femur, ``thigh_l`` -> thigh l), a side word (left/right, l/r, as a
   prefix, suffix or glued on) picks the side, the other words the part (UpLeg/UpperLeg/Thigh/Femur/Hip,
   Leg/LowerLeg/Calf/Shin/Knee/Tibia, Foot/Ankle, Arm/UpperArm/Shoulder/Humerus, ForeArm/LowerArm/Elbow/
   Radius, Hand/Wrist, Collar/Clavicle/Shoulder, Spine/Back/Chest/Thorax/Waist). Twist, share, roll, end
   and helper bones never match. The hierarchy settles what the names leave open: the ankle is found
   first, the knee is its nearest knee-named ancestor, the hip the knee's nearest hip-named ancestor (so
   CMU's ``LHipJoint`` above ``LeftUpLeg`` loses), and a side's "Shoulder" is the clavicle when another
   arm-named joint lies between it and the elbow; the pelvis is the common ancestor of both hips and the
   head, the chest that of both shoulders and the head.

A user map file (YAML) maps target joint names to source joint names (``lfemur: Bip01_L_Thigh``) for
anything else.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from anima.errors import MalformedFileError
from anima.motion.skeleton import Skeleton


def _sided(table: dict[str, str], left: str, right: str) -> dict[str, str]:
    """Role table for both sides from one side's names with ``{s}`` for the side marker."""
    out = {}
    for part, pattern in table.items():
        out[f"l_{part}"] = pattern.format(s=left)
        out[f"r_{part}"] = pattern.format(s=right)
    return out


RIGS: dict[str, dict[str, str]] = {
    "cmu-asf": {
        "pelvis": "root", "spine": "lowerback", "spine1": "upperback", "chest": "thorax", "neck": "lowerneck",
        "neck1": "upperneck", "head": "head",
        **_sided({"hip": "{s}femur", "knee": "{s}tibia", "ankle": "{s}foot", "toe": "{s}toes",
                  "clavicle": "{s}clavicle", "shoulder": "{s}humerus", "elbow": "{s}radius", "wrist": "{s}wrist",
                  "hand": "{s}hand"}, "l", "r"),
    },
    "cmu-bvh": {
        "pelvis": "Hips", "spine": "LowerBack", "spine1": "Spine", "chest": "Spine1", "neck": "Neck",
        "neck1": "Neck1", "head": "Head",
        **_sided({"hip": "{s}UpLeg", "knee": "{s}Leg", "ankle": "{s}Foot", "toe": "{s}ToeBase",
                  "clavicle": "{s}Shoulder", "shoulder": "{s}Arm", "elbow": "{s}ForeArm", "wrist": "{s}Hand",
                  "hand": "{s}FingerBase"}, "Left", "Right"),
    },
    "iclone": {
        "pelvis": "CC_Base_Hip", "spine": "CC_Base_Waist", "spine1": "CC_Base_Spine01", "chest": "CC_Base_Spine02",
        "neck": "CC_Base_NeckTwist01", "neck1": "CC_Base_NeckTwist02", "head": "CC_Base_Head",
        **_sided({"hip": "CC_Base_{s}_Thigh", "knee": "CC_Base_{s}_Calf", "ankle": "CC_Base_{s}_Foot",
                  "toe": "CC_Base_{s}_ToeBase", "clavicle": "CC_Base_{s}_Clavicle", "shoulder": "CC_Base_{s}_Upperarm",
                  "elbow": "CC_Base_{s}_Forearm", "wrist": "CC_Base_{s}_Hand"}, "L", "R"),
    },
    "mixamo": {
        "pelvis": "Hips", "spine": "Spine", "spine1": "Spine1", "chest": "Spine2", "neck": "Neck", "head": "Head",
        **_sided({"hip": "{s}UpLeg", "knee": "{s}Leg", "ankle": "{s}Foot", "toe": "{s}ToeBase",
                  "clavicle": "{s}Shoulder", "shoulder": "{s}Arm", "elbow": "{s}ForeArm", "wrist": "{s}Hand"},
                 "Left", "Right"),
    },
    "deepmimic": {
        "pelvis": "root", "chest": "chest", "neck": "neck",
        **_sided({"hip": "{s}_hip", "knee": "{s}_knee", "ankle": "{s}_ankle", "shoulder": "{s}_shoulder",
                  "elbow": "{s}_elbow", "wrist": "{s}_wrist"}, "left", "right"),
    },
    "amp": {
        "pelvis": "pelvis", "chest": "torso", "neck": "head",  # AMP's "head" joint sits at the neck's base
        **_sided({"hip": "{s}_thigh", "knee": "{s}_shin", "ankle": "{s}_foot", "shoulder": "{s}_upper_arm",
                  "elbow": "{s}_lower_arm", "wrist": "{s}_hand"}, "left", "right"),
    },
}  # fmt: skip
RIG_MIN_COVERAGE = 0.8  # share of a rig's names a skeleton must hold to be read with that rig's table
_RIG_PREFIX = re.compile(r"^mixamorig\d*[:_]")  # Mixamo exports prefix every joint


@dataclass(frozen=True)
class RoleMatch:
    """Roles of one skeleton's joints and how they were found (``rig:cmu-bvh`` or ``name matcher``)."""

    roles: dict[str, str]  # role -> joint name
    method: str

    def role_of(self, joint: str) -> str | None:
        return next((r for r, j in self.roles.items() if j == joint), None)


def _strip_prefix(name: str) -> str:
    return _RIG_PREFIX.sub("", name)


def match_rig(skeleton: Skeleton) -> RoleMatch | None:
    """Roles from the built-in rig table that best covers the skeleton's names, if any covers enough."""
    names = {_strip_prefix(n): n for n in skeleton.names}
    best, coverage = None, 0.0
    for rig, table in RIGS.items():
        share = sum(j in names for j in table.values()) / len(table)
        if share > coverage:
            best, coverage = rig, share
    if best is None or coverage < RIG_MIN_COVERAGE:
        return None
    return RoleMatch({r: names[j] for r, j in RIGS[best].items() if j in names}, f"rig:{best}")


# ------------------------------------------------------------------------------------------ name matcher
_EXCLUDED = re.compile(r"twist|share|roll|end|nub|helper|ik|pole|target|eye|jaw|finger|thumb|index|middle|ring|"
                       r"pinky|toe\d|teeth|tongue|breast|dummy", re.IGNORECASE)
_PARTS = {
    "hip": r"upleg|upperleg|thigh|femur|hip|hipjoint",
    "knee": r"leg|lowerleg|lowleg|calf|shin|knee|tibia",
    "ankle": r"foot|ankle",
    "toe": r"toe|toes|toebase|ball",
    "clavicle": r"collar|clavicle|shoulder",
    "shoulder": r"arm|upperarm|humerus|shoulder",
    "elbow": r"forearm|lowerarm|elbow|radius",
    "wrist": r"hand|wrist",
    "pelvis": r"hips|pelvis|root|hip",
    "spine": r"spine\d*|back|lowerback|upperback|waist|torso|abdomen|chest|thorax",
    "neck": r"(lower|upper)?neck\d*",
    "head": r"head",
}
_SIDE_WORDS = {"left": "l", "l": "l", "right": "r", "r": "r"}
# part words that a one-letter side may be glued onto (CMU ASF's ``lfemur``, ``rhumerus``)
_GLUED_PART = re.compile(r"^([lr])(femur|tibia|foot|toes|clavicle|humerus|radius|wrist|hand|hip|thigh|knee|"
                         r"ankle|shoulder|elbow|upperarm|forearm|upleg|leg|arm|calf|shin|collar)$")


def _words(name: str) -> list[str]:
    """``LeftUpLeg`` -> left up leg; ``CC_Base_L_Thigh`` -> cc base l thigh; ``lfemur`` -> l femur."""
    spaced = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", _strip_prefix(name))
    words = [w.lower() for w in re.split(r"[^A-Za-z0-9]+", spaced) if w]
    out = []
    for w in words:
        glued = _GLUED_PART.match(w)
        out.extend([glued.group(1), glued.group(2)] if glued and w not in _SIDE_WORDS else [w])
    return out


def _describe(name: str) -> tuple[str | None, str]:
    """(side or None, the part words joined) of a joint name."""
    words = _words(name)
    sides = [_SIDE_WORDS[w] for w in words if w in _SIDE_WORDS]
    rest = "".join(w for w in words if w not in _SIDE_WORDS and w not in ("cc", "base", "bip01", "joint", "bone"))
    return (sides[0] if sides else None), rest


class _Tree:
    def __init__(self, skeleton: Skeleton):
        self.skel = skeleton
        self.info = [_describe(n) for n in skeleton.names]
        self.excluded = [bool(_EXCLUDED.search(n)) for n in skeleton.names]

    def ancestors(self, i: int) -> list[int]:
        """Nearest first."""
        out, p = [], self.skel.joints[i].parent
        while p >= 0:
            out.append(p)
            p = self.skel.joints[p].parent
        return out

    def depth(self, i: int) -> int:
        return len(self.ancestors(i))

    def is_part(self, i: int, part: str, side: str | None) -> bool:
        got_side, rest = self.info[i]
        if self.excluded[i] or got_side != side:
            return False
        if part == "hip" and side and re.fullmatch(r"hipjoint", rest):
            return True  # CMU's LHipJoint still names a hip (nearest-ancestor rules pick UpLeg below it)
        return re.fullmatch(_PARTS[part], rest) is not None

    def nearest_ancestor(self, i: int | None, part: str, side: str | None) -> int | None:
        if i is None:
            return None
        return next((a for a in self.ancestors(i) if self.is_part(a, part, side)), None)

    def shallowest(self, part: str, side: str | None, below: str | None = None) -> int | None:
        """The shallowest joint of ``part`` that has an ancestor of part ``below`` (same side)."""
        cands = [i for i in range(self.skel.num_joints) if self.is_part(i, part, side)
                 and (below is None or self.nearest_ancestor(i, below, side) is not None)]
        return min(cands, key=self.depth) if cands else None

    def common_ancestor(self, joints: list[int]) -> int | None:
        if not joints:
            return None
        chains = [[j, *self.ancestors(j)] for j in joints]
        shared = set(chains[0]).intersection(*chains[1:])
        return next((j for j in chains[0] if j in shared), None)


def _match_limbs(tree: _Tree, side: str) -> dict[str, int | None]:
    ankle = tree.shallowest("ankle", side, below="knee")
    knee = tree.nearest_ancestor(ankle, "knee", side)
    hip = tree.nearest_ancestor(knee, "hip", side)
    toes = [i for i in range(tree.skel.num_joints) if ankle is not None and ankle in tree.ancestors(i)
            and tree.is_part(i, "toe", side)]
    wrist = tree.shallowest("wrist", side, below="elbow")
    elbow = tree.nearest_ancestor(wrist, "elbow", side)
    shoulder = tree.nearest_ancestor(elbow, "shoulder", side)
    clavicle = tree.nearest_ancestor(shoulder, "clavicle", side)
    return {"hip": hip, "knee": knee, "ankle": ankle, "toe": min(toes, key=tree.depth) if toes else None,
            "clavicle": clavicle, "shoulder": shoulder, "elbow": elbow, "wrist": wrist}


def _match_spine(tree: _Tree, limbs: dict[str, int | None]) -> dict[str, int | None]:
    head = tree.shallowest("head", None)
    hips = [j for j in (limbs["l_hip"], limbs["r_hip"]) if j is not None]
    shoulders = [j for j in (limbs["l_clavicle"] or limbs["l_shoulder"], limbs["r_clavicle"] or limbs["r_shoulder"])
                 if j is not None]
    top = [head] if head is not None else []
    pelvis = tree.common_ancestor(hips + top)
    chest = tree.common_ancestor(shoulders + top) if shoulders else None
    out: dict[str, int | None] = {"pelvis": pelvis, "head": head, "chest": chest if chest != pelvis else None}
    end = head if head is not None else tree.shallowest("neck", None)  # a rig may end at a neck (DeepMimic)
    if end is not None:
        path = [a for a in reversed(tree.ancestors(end)) if pelvis is None or pelvis in tree.ancestors(a)]
        path += [end] if head is None else []
        necks = [a for a in path if tree.is_part(a, "neck", None) and (chest is None or chest in tree.ancestors(a))]
        out["neck"], out["neck1"] = [*necks, None, None][:2]
        spine = [a for a in path if tree.is_part(a, "spine", None) and (chest is None or a in tree.ancestors(chest))]
        out["spine"] = spine[0] if spine else None
        out["spine1"] = spine[-1] if len(spine) > 1 else None
    return out


def match_names(skeleton: Skeleton) -> RoleMatch:
    """Roles by the name matcher (see the module docstring); roles it cannot place are left out."""
    tree = _Tree(skeleton)
    found: dict[str, int | None] = {}
    for side in ("l", "r"):
        found.update({f"{side}_{part}": j for part, j in _match_limbs(tree, side).items()})
    found.update(_match_spine(tree, found))
    return RoleMatch({r: skeleton.names[j] for r, j in found.items() if j is not None}, "name matcher")


def match_roles(skeleton: Skeleton) -> RoleMatch:
    """A built-in rig table when one fits the skeleton, else the name matcher."""
    return match_rig(skeleton) or match_names(skeleton)


def read_map_file(path: str | Path) -> dict[str, str]:
    """A user joint map: YAML ``target_joint: source_joint`` pairs."""
    path = Path(path)
    try:
        text = path.read_text()
        data = yaml.safe_load(text)
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise MalformedFileError(path, f"invalid YAML: {exc}", mark.line + 1 if mark else None) from None
    if not isinstance(data, dict) or not data:
        raise MalformedFileError(path, "expected a mapping of target joint -> source joint")
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            line = next((i + 1 for i, ln in enumerate(text.splitlines()) if ln.strip().startswith(f"{key}:")), None)
            raise MalformedFileError(path, f"entry {key!r}: {value!r} must map a joint name to a joint name", line)
    return dict(data)


def joint_map_between(source: Skeleton, target: Skeleton) -> tuple[dict[str, str], RoleMatch, RoleMatch]:
    """Target joint -> source joint for every role both skeletons have, plus joints of the same name that
    no role covers (fingers of two CMU skeletons), with both role matches."""
    src, dst = match_roles(source), match_roles(target)
    mapping = {dst.roles[r]: src.roles[r] for r in dst.roles if r in src.roles}
    used = set(mapping.values())
    mapping |= {n: n for n in target.names if n in source.names and n not in mapping and n not in used}
    return mapping, src, dst


def format_map(mapping: dict[str, str], src: RoleMatch | None, dst: RoleMatch | None, target: Skeleton) -> str:
    """The joint map as aligned text lines: target joint, role, source joint (or ``-``)."""
    how = f"source {src.method} -> target {dst.method}" if src and dst else "map file"
    lines = [f"joint map ({how}):"]
    for joint in target.names:
        role = dst.role_of(joint) if dst else None
        lines.append(f"  {joint:<14} {role or '':<12} <- {mapping.get(joint, '-')}")
    return "\n".join(lines)
