"""Named humanoids. Each preset is a skeleton (shipped with anima) reduced to the bodies it simulates.

- ``cmu08``: the thesis's imitation humanoid, built from CMU subject 08: 20 bodies, 38 DoFs (6 root +
  32 hinges). Kept with hinges: femur (3), tibia (1), foot (2), upperback (3), lowerneck (3),
  clavicle (2), humerus (3), radius (1), wrist (1); kept as rigid bodies without hinges: lowerback,
  thorax, head (their rotations are dropped); removed: hip joints (folded into the root), toes,
  upperneck, hands, fingers, thumbs. The hinged joints are exactly the groups of the thesis code's
  PD-gain table (+ wrists), which is how 38 DoFs in 20 bodies come out.
- ``cmu08-full``: every bone of subject 08 with its own DoFs (31 bodies, 62 DoFs).
- ``deepmimic``: DeepMimic's humanoid3d character (15 bodies; spherical joints as 3 hinges).

:func:`humanoid_skeleton` picks the humanoid for a clip: a preset by name, or ``auto``.
"""

from __future__ import annotations

from collections.abc import Callable

from anima.humanoid.joint_map import match_rig
from anima.motion.asf_amc import read_asf
from anima.motion.deepmimic import read_character
from anima.motion.motion import Motion
from anima.motion.skeleton import Skeleton
from anima.paths import ASSETS, MOCAP_ASSETS

CMU08_BODIES = [
    "root", "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot", "lowerback", "upperback", "thorax",
    "lowerneck", "head", "lclavicle", "lhumerus", "lradius", "lwrist", "rclavicle", "rhumerus", "rradius",
    "rwrist",
]  # fmt: skip
CMU08_LOCKED = ("lowerback", "thorax", "head")


def cmu08_full() -> Skeleton:
    return read_asf(MOCAP_ASSETS / "08.asf")


def cmu08() -> Skeleton:
    return cmu08_full().subset(CMU08_BODIES, locked=CMU08_LOCKED)


def deepmimic() -> Skeleton:
    return read_character(ASSETS / "characters" / "deepmimic_humanoid3d.txt")


PRESETS: dict[str, Callable[[], Skeleton]] = {"cmu08": cmu08, "cmu08-full": cmu08_full, "deepmimic": deepmimic}


def load_preset(name: str) -> Skeleton:
    try:
        return PRESETS[name]()
    except KeyError:
        raise KeyError(f"unknown humanoid preset {name!r}; presets: {sorted(PRESETS)}") from None


AUTO = "auto"


def humanoid_skeleton(name: str, motion: Motion) -> Skeleton:
    """The skeleton of the humanoid that plays ``motion``: preset ``name``, or for ``auto`` the thesis
    humanoid ``cmu08`` when the clip is CMU ASF/AMC (any subject: the rig is the same) and otherwise a
    humanoid built from the clip's own skeleton, so no clip is silently played on a body it does not fit."""
    if name != AUTO:
        return load_preset(name)
    rig = match_rig(motion.skeleton)
    if motion.source is not None and motion.source.format == "asf/amc" and rig and rig.method == "rig:cmu-asf":
        return cmu08()
    return motion.skeleton if motion.skeleton.depth_first_order() == list(range(motion.skeleton.num_joints)) \
        else motion.depth_first().skeleton
