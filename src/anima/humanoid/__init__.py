"""Humanoids built from skeletons with MjSpec, presets, and motion -> joint coordinates."""

from anima.humanoid.builder import Humanoid, HumanoidConfig, build_humanoid, build_spec
from anima.humanoid.presets import PRESETS, load_preset
from anima.humanoid.retarget import ground, motion_to_qpos, qpos_to_qvel, retarget

__all__ = [
    "PRESETS", "Humanoid", "HumanoidConfig", "build_humanoid", "build_spec", "ground", "load_preset",
    "motion_to_qpos", "qpos_to_qvel", "retarget",
]  # fmt: skip
