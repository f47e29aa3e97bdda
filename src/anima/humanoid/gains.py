"""PD gains, torque limits and capsule radii per joint group.

Gains and limits follow the thesis code's table for the CMU humanoid (digest ch. 2.2 [code]); joints
of other rigs are assigned to a group by keywords in their names. kd = kp / 10.
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class JointGroup:
    name: str
    pattern: str  # regex on the lowercase joint name
    kp: float  # N m / rad
    torque_limit: float  # N m
    radius: float  # capsule radius, m


# First match wins; order from specific to general.
JOINT_GROUPS: tuple[JointGroup, ...] = (
    JointGroup("foot", r"foot|ankle|toe", 400.0, 150.0, 0.04),
    JointGroup("tibia", r"tibia|knee|calf|shin|leg(?!.*up)", 500.0, 150.0, 0.055),
    JointGroup("upperback", r"back|spine|chest|thorax|waist|torso|abdomen|pelvis|root|base_hip$", 1000.0, 200.0, 0.08),
    JointGroup("femur", r"femur|hip|thigh|upleg", 500.0, 200.0, 0.075),
    JointGroup("radius", r"radius|elbow|forearm|lowerarm|wrist|hand|finger|thumb", 300.0, 60.0, 0.04),
    JointGroup("humerus", r"humerus|upperarm|shoulder|arm", 400.0, 100.0, 0.05),
    JointGroup("clavicle", r"clavicle|collar", 400.0, 100.0, 0.04),
    JointGroup("lowerneck", r"neck|head", 200.0, 50.0, 0.045),
)
DEFAULT_GROUP = JointGroup("other", r".*", 300.0, 100.0, 0.04)
KD_RATIO = 0.1
HEAD_RADIUS = 0.1


def group_of(joint_name: str) -> JointGroup:
    name = joint_name.lower()
    for g in JOINT_GROUPS:
        if re.search(g.pattern, name):
            return g
    return DEFAULT_GROUP
