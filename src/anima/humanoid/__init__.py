"""Humanoids built from skeletons with MjSpec, presets, and motion -> joint coordinates."""

from anima.humanoid.builder import (
    Humanoid,
    HumanoidConfig,
    build_humanoid,
    build_spec,
    scale_segments,
    segment_lengths,
)
from anima.humanoid.joint_map import joint_map_between, read_map_file
from anima.humanoid.presets import AUTO, PRESETS, humanoid_skeleton, load_preset
from anima.humanoid.retarget import (
    RetargetError,
    bone_direction_cosines,
    ground,
    motion_to_qpos,
    qpos_to_qvel,
    retarget,
)

__all__ = [
    "AUTO", "PRESETS", "Humanoid", "HumanoidConfig", "RetargetError", "bone_direction_cosines", "build_humanoid",
    "build_spec", "ground", "humanoid_skeleton", "joint_map_between", "load_preset", "motion_to_qpos",
    "qpos_to_qvel", "read_map_file", "retarget", "scale_segments", "segment_lengths",
]  # fmt: skip
