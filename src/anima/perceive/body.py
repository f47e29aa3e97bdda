"""The humanoid fitted to the estimate: ``cmu08`` with its segments scaled to the bone lengths of KinPose's
estimate (issue 13: "the humanoid built per subject from the 15-joint skeleton's bone lengths, or ``cmu08``
scaled"), built with :func:`anima.humanoid.scale_segments`.

**Bone lengths** (:func:`estimate_bone_lengths`): per HumanEva bone, the median over the sequence of the
estimate's length, the left and right bones averaged (a body is symmetric; the mean halves the estimate's
noise). Only the input's estimate is used, never the ground truth: at test time only the keypoints and the
estimate exist. The median over the whole sequence is a sequence-level (offline) choice, like the
``tracked_bones`` row's.

**Modes** (:data:`BODIES`):

- ``cmu08``: the unscaled humanoid the tracker was trained on.
- ``uniform``: every body by one factor, the estimate's height over ``cmu08``'s, the height being the chain
  ankle - knee - hip - pelvis - thorax - head of :data:`HEIGHT_CHAIN`.
- ``segments``: per group of bodies (:data:`SEGMENTS`: each thigh, each shin, the hips, the trunk ...) the
  factor that gives the HumanEva bone the group carries the estimated length, found by fixed-point
  iterations ``f <- f * wanted / current`` on the rest pose's points through the IK's joint map (the
  pelvis and thorax points sit at fixed offsets from the hips and shoulders, so a bone's length is not
  proportional to its factor; the iteration converges because it is monotone in it); the bodies no HumanEva
  bone measures (feet, hands, head) by the height factor. Factors are clipped to ``[1 / limit, limit]``
  (``limit``: :data:`anima.perceive.config.BODY_LIMIT` by default, picked on the validation carve): the
  tracker was trained on ``cmu08`` and tolerates a body only so far from it.
"""

from __future__ import annotations

import numpy as np

from anima.motion.skeleton import Skeleton
from anima.perceive.config import BODIES, BODY_LIMIT
from anima.perceive.humaneva import JOINTS, PARENTS

SEGMENTS: dict[str, tuple[str, ...]] = {
    "lhip": ("root",), "thorax": ("lowerback", "upperback", "thorax"), "head": ("lowerneck",),
    "lsho": ("lclavicle",), "lkne": ("lfemur",), "lank": ("ltibia",), "lelb": ("lhumerus",), "lwri": ("lradius",),
    "rsho": ("rclavicle",), "rkne": ("rfemur",), "rank": ("rtibia",), "relb": ("rhumerus",), "rwri": ("rradius",),
}  # fmt: skip
"""HumanEva bone (named by its child joint) -> the ``cmu08`` bodies whose segments make it. Each side has its
own factors (``cmu08``'s legs differ by 2 cm), the wanted lengths are symmetric. The root carries both hips:
``rhip`` has the same length by symmetry."""
HEIGHT_CHAIN = ("lank", "lkne", "lhip", "thorax", "head")
"""The bones (child joints) whose lengths sum to the height of ``uniform``: ankle to head."""
FIT_ITERATIONS = 30


def _mirror(name: str) -> str:
    """The other side's joint (``lkne`` <-> ``rkne``); the pelvis, thorax and head are their own."""
    return {"l": "r", "r": "l"}[name[0]] + name[1:] if name[0] in "lr" else name


def estimate_bone_lengths(joints: np.ndarray) -> np.ndarray:
    """``[15]``: each HumanEva bone's (indexed by its child joint; 0 for the pelvis) median length over the
    sequence ``joints [T, 15, 3]``, left and right averaged."""
    joints = np.asarray(joints, np.float64)
    lengths = np.array([np.median(np.linalg.norm(joints[:, j] - joints[:, p], axis=-1)) if p >= 0 else 0.0
                        for j, p in enumerate(PARENTS)])
    return 0.5 * (lengths + lengths[[JOINTS.index(_mirror(n)) for n in JOINTS]])


def _rest_bone_lengths(skeleton: Skeleton) -> np.ndarray:
    from anima.perceive.ik import HumanEvaIK

    return HumanEvaIK(skeleton).bone_lengths


def height_factor(skeleton: Skeleton, lengths: np.ndarray, limit: float = BODY_LIMIT) -> float:
    """The estimate's height (:data:`HEIGHT_CHAIN`) over the skeleton's, clipped to ``[1 / limit, limit]``."""
    chain = [JOINTS.index(n) for n in HEIGHT_CHAIN]
    ratio = float(np.sum(lengths[chain]) / np.sum(_rest_bone_lengths(skeleton)[chain]))
    return float(np.clip(ratio, 1.0 / limit, limit))


def body_scales(skeleton: Skeleton, lengths: np.ndarray, mode: str, limit: float = BODY_LIMIT) -> dict[str, float]:
    """The factors of :func:`anima.humanoid.scale_segments` that fit ``skeleton`` to the bone lengths
    ``lengths [15]`` (:func:`estimate_bone_lengths`) in ``mode`` (module docstring)."""
    from anima.humanoid import scale_segments

    if mode not in BODIES:
        raise ValueError(f"unknown body {mode!r}; bodies: {BODIES}")
    if limit < 1.0:
        raise ValueError(f"the body's factor limit must be >= 1, got {limit}")
    if mode == "cmu08":
        return {}
    scales = dict.fromkeys(skeleton.names, height_factor(skeleton, lengths, limit))
    if mode == "uniform":
        return scales
    wanted = {bone: lengths[JOINTS.index(bone)] for bone in SEGMENTS}
    for _ in range(FIT_ITERATIONS):
        current = _rest_bone_lengths(scale_segments(skeleton, scales))
        for bone, bodies in SEGMENTS.items():
            factor = float(np.clip(scales[bodies[0]] * wanted[bone] / current[JOINTS.index(bone)], 1 / limit, limit))
            scales.update(dict.fromkeys(bodies, factor))
    return scales


def fitted_skeleton(skeleton: Skeleton, estimate: np.ndarray, mode: str, limit: float = BODY_LIMIT) -> Skeleton:
    """``skeleton`` scaled (``mode``, module docstring) to the bone lengths of ``estimate [T, 15, 3]``."""
    from anima.humanoid import scale_segments

    return scale_segments(skeleton, body_scales(skeleton, estimate_bone_lengths(estimate), mode, limit))
