"""Virtual cameras: CMU mocap in HumanEva's 15-joint format, seen by cameras like HumanEva's.

**Joint map** (:func:`anchors_of`; CMU ASF skeletons, those of every CMU subject and of the ``cmu08``
humanoid): every HumanEva joint is a point fixed to one CMU body (:class:`Anchor`):

| HumanEva | CMU |
|---|---|
| lsho, lelb, lwri | the starts of ``lhumerus``, ``lradius``, ``lwrist`` |
| rsho, relb, rwri | the starts of ``rhumerus``, ``rradius``, ``rwrist`` |
| lhip, lkne, lank | the starts of ``lfemur``, ``ltibia``, ``lfoot`` |
| rhip, rkne, rank | the starts of ``rfemur``, ``rtibia``, ``rfoot`` |
| pelvis | on the root body: 4.9 cm behind and 1 cm above the midpoint of the hip joints |
| thorax | on the ``thorax`` body: 3.8 cm in front of and 1.5 cm above the midpoint of the shoulders |
| head | the end of the ``head`` bone (HumanEva's head point is ~30 cm above the thorax) |

The pelvis and thorax offsets are where HumanEva has those points (:data:`PELVIS_BEHIND_HIPS_M`); the
midpoints themselves would put the root 5 cm off, and every root-relative joint with it. Both skeletons use
the subject's own left (``l``) and right (left/right checked by the walking direction agreeing with
``(left - right) x up`` on both datasets). The proportions differ (CMU's hip joints are ~20 cm apart,
HumanEva's ~10 cm), so the virtual views are extra *motion*, not the same skeleton.

**Camera prior** (:class:`CameraPrior`, from the recovered HumanEva cameras): focal length, principal point,
camera height and horizontal distance to the capture area are drawn uniformly within the range of the 9
recovered cameras (widened by ``margin``); the azimuth is uniform; the camera is static and looks at the
clip's mean pelvis position (:func:`anima.glamr.geometry.look_at`, no roll). No lens distortion.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path
from anima.perceive.cameras import Camera
from anima.perceive.humaneva import FPS, IMAGE_SIZE, JOINTS, PELVIS

CMU_JOINT_MAP = {
    "lsho": "lhumerus", "lelb": "lradius", "lwri": "lwrist",
    "rsho": "rhumerus", "relb": "rradius", "rwri": "rwrist",
    "lhip": "lfemur", "lkne": "ltibia", "lank": "lfoot",
    "rhip": "rfemur", "rkne": "rtibia", "rank": "rfoot",
}  # fmt: skip
"""HumanEva limb joint -> CMU joint (bone start); the pelvis, thorax and head are derived (module docstring)."""
CACHE_FORMAT = "anima.perceive.cmu15/2"  # /2: the pelvis and thorax of anchors_of
MIN_FRAMES = 30


PELVIS_BEHIND_HIPS_M = 0.049
PELVIS_ABOVE_HIPS_M = 0.010
THORAX_BEFORE_SHOULDERS_M = 0.038
THORAX_ABOVE_SHOULDERS_M = 0.015
"""Where HumanEva's pelvis and thorax points sit on the body: the medians over the ``Train`` frames of the
pelvis minus the midpoint of the hips and the thorax minus the midpoint of the shoulders, along the body's
forward (``(lhip - rhip) x up``) and up axes (``python3 experiments/perceive_joint_offsets.py``). The
pelvis point is behind the hip line (near the sacrum) and the thorax point in front of the shoulders."""


@dataclasses.dataclass(frozen=True)
class Anchor:
    """A point fixed in a skeleton joint's frame: ``joint`` name and ``offset`` (m, joint frame)."""

    joint: str
    offset: np.ndarray


def anchors_of(skeleton, joint_map: dict[str, str] = CMU_JOINT_MAP) -> list[Anchor]:
    """For each HumanEva joint, the point of a CMU skeleton it is (module docstring).

    ``joint_map`` maps the limb joints to bone starts. The pelvis is a point of the root body and the
    thorax one of the ``thorax`` body, placed from the rest pose by the offsets above (a CMU skeleton's root
    frame is x left, y up, z forward); the head is the end of the ``head`` bone."""
    from anima.motion.rotations import quat_conj, quat_mul, quat_rotate

    rest = skeleton.rest_positions()
    mid = lambda a, b: 0.5 * (rest[skeleton.index(a)] + rest[skeleton.index(b)])  # noqa: E731
    pelvis = mid("lfemur", "rfemur") + np.array([0.0, PELVIS_ABOVE_HIPS_M, -PELVIS_BEHIND_HIPS_M])
    thorax = mid("lhumerus", "rhumerus") + np.array([0.0, THORAX_ABOVE_SHOULDERS_M, THORAX_BEFORE_SHOULDERS_M])
    frame, i = np.array([1.0, 0.0, 0.0, 0.0]), skeleton.index("thorax")
    while i >= 0:  # the thorax frame at rest, in the root frame
        frame, i = quat_mul(skeleton.joints[i].rest_quat, frame), skeleton.joints[i].parent
    in_thorax = quat_rotate(quat_conj(frame), thorax - rest[skeleton.index("thorax")])
    derived = {"pelvis": Anchor(skeleton.names[0], pelvis), "thorax": Anchor("thorax", in_thorax),
               "head": Anchor("head", skeleton.joints[skeleton.index("head")].bone_end.copy())}
    return [derived[name] if name in derived else Anchor(joint_map[name], np.zeros(3)) for name in JOINTS]


def cmu_to_humaneva(motion) -> np.ndarray:
    """World joints ``[T, 15, 3]`` (m, HumanEva order) of a CMU :class:`anima.motion.Motion`."""
    from anima.motion.rotations import quat_rotate

    pos, rot = motion.global_transforms()
    skel = motion.skeleton
    return np.stack([pos[:, skel.index(a.joint)] + quat_rotate(rot[:, skel.index(a.joint)], a.offset)
                     for a in anchors_of(skel)], axis=1)


def _clips_digest(clips: list[Path]) -> str:
    h = hashlib.sha256()
    for c in clips:
        h.update(f"{c.name}:{c.stat().st_size}:{c.stat().st_mtime_ns}\n".encode())
    return h.hexdigest()


def load_cmu15(clips: list[Path], cache: Path | None = None) -> dict[str, np.ndarray]:
    """``clip name -> [T, 15, 3]`` at HumanEva's 60 Hz for every clip of at least ``MIN_FRAMES`` frames.
    With ``cache`` (an npz path) the converted joints are reused while the clip files are unchanged."""
    from anima.motion import load_motion

    digest = _clips_digest(clips)
    if cache is not None and cache.is_file():
        with np.load(cache, allow_pickle=False) as f:
            if str(f["format"]) == CACHE_FORMAT and str(f["digest"]) == digest:
                names = json.loads(str(f["names"]))
                return {n: f[f"clip{i}"] for i, n in enumerate(names)}
    out = {}
    for clip in clips:
        joints = cmu_to_humaneva(load_motion(clip).resample(FPS))
        if len(joints) >= MIN_FRAMES:
            out[clip.stem] = joints.astype(np.float32)
    if cache is not None:
        with atomic_path(cache) as tmp:
            np.savez(tmp, format=CACHE_FORMAT, digest=digest, names=json.dumps(list(out)),
                     **{f"clip{i}": v for i, v in enumerate(out.values())})
    return out


@dataclasses.dataclass(frozen=True)
class CameraPrior:
    """Ranges ``(lo, hi)`` of the virtual cameras' parameters (module docstring)."""

    focal: tuple[float, float]
    cx: tuple[float, float]
    cy: tuple[float, float]
    height: tuple[float, float]
    distance: tuple[float, float]
    size: tuple[int, int] = IMAGE_SIZE

    @classmethod
    def from_cameras(cls, cameras: list[Camera], area_center: np.ndarray, margin: float = 0.1) -> CameraPrior:
        """The range of ``cameras`` (each widened by ``margin`` of its value) around the capture area's
        center ``[3]`` (world)."""
        def span(values: list[float]) -> tuple[float, float]:
            return float(min(values) * (1 - margin)), float(max(values) * (1 + margin))

        centers = np.array([c.center for c in cameras])
        return cls(focal=span([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras]),
                   cx=span([c.K[0, 2] for c in cameras]), cy=span([c.K[1, 2] for c in cameras]),
                   height=span(list(centers[:, 2])),
                   distance=span(list(np.linalg.norm(centers[:, :2] - area_center[:2], axis=1))),
                   size=cameras[0].size)

    def draw(self, target: np.ndarray, rng: np.random.Generator) -> Camera:
        """A static camera looking at ``target [3]`` (world)."""
        from anima.glamr.geometry import look_at

        azimuth = rng.uniform(-np.pi, np.pi)
        distance, height = rng.uniform(*self.distance), rng.uniform(*self.height)
        eye = np.array([target[0] + distance * np.cos(azimuth), target[1] + distance * np.sin(azimuth), height])
        rot, trans = look_at(eye[None], np.asarray(target, float)[None])
        f = rng.uniform(*self.focal)
        k = np.array([[f, 0.0, rng.uniform(*self.cx)], [0.0, f, rng.uniform(*self.cy)], [0.0, 0.0, 1.0]])
        return Camera(k, rot[0], trans[0], np.zeros(2), self.size)


def virtual_view(joints: np.ndarray, prior: CameraPrior, rng: np.random.Generator) -> tuple[Camera, np.ndarray]:
    """A camera drawn from ``prior`` looking at the mean pelvis of ``joints [T, 15, 3]``, and the keypoints
    ``[T, 15, 2]`` (px) it sees."""
    camera = prior.draw(joints[:, PELVIS].mean(0), rng)
    return camera, camera.project(joints)
