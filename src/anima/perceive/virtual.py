"""Virtual cameras: CMU mocap in HumanEva's 15-joint format, seen by cameras like HumanEva's.

**Joint map** (CMU ASF skeleton, the one of every CMU subject and of the ``cmu08`` humanoid; a CMU joint's
position is the start of its bone, :meth:`anima.motion.Motion.global_transforms`):

| HumanEva | CMU |
|---|---|
| pelvis | midpoint of ``lfemur`` and ``rfemur`` (the hip joints; CMU's ``root`` sits ~10 cm higher) |
| thorax | ``lowerneck`` (base of the neck, where the clavicles start: HumanEva's thorax is at shoulder height) |
| lsho, lelb, lwri | ``lhumerus``, ``lradius``, ``lwrist`` |
| rsho, relb, rwri | ``rhumerus``, ``rradius``, ``rwrist`` |
| lhip, lkne, lank | ``lfemur``, ``ltibia``, ``lfoot`` |
| rhip, rkne, rank | ``rfemur``, ``rtibia``, ``rfoot`` |
| head | the end of CMU's ``head`` bone (HumanEva's head point is ~30 cm above the thorax) |

Both use the subject's own left (``l``) and right. The proportions differ a little (CMU's hip joints are
~18 cm apart, HumanEva's ~10 cm), so the virtual views are extra *motion*, not the same skeleton.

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
    "thorax": "lowerneck",
    "lsho": "lhumerus", "lelb": "lradius", "lwri": "lwrist",
    "rsho": "rhumerus", "relb": "rradius", "rwri": "rwrist",
    "lhip": "lfemur", "lkne": "ltibia", "lank": "lfoot",
    "rhip": "rfemur", "rkne": "rtibia", "rank": "rfoot",
}  # fmt: skip
"""HumanEva joint -> CMU joint (bone start); pelvis and head are derived (module docstring)."""
CACHE_FORMAT = "anima.perceive.cmu15/1"
MIN_FRAMES = 30


def cmu_to_humaneva(motion) -> np.ndarray:
    """World joints ``[T, 15, 3]`` (m, HumanEva order) of a CMU :class:`anima.motion.Motion`."""
    from anima.motion.rotations import quat_rotate

    skel = motion.skeleton
    pos, rot = motion.global_transforms()
    out = np.zeros((motion.num_frames, len(JOINTS), 3))
    for i, name in enumerate(JOINTS):
        if name in CMU_JOINT_MAP:
            out[:, i] = pos[:, skel.index(CMU_JOINT_MAP[name])]
    out[:, PELVIS] = 0.5 * (pos[:, skel.index("lfemur")] + pos[:, skel.index("rfemur")])
    head = skel.index("head")
    out[:, JOINTS.index("head")] = pos[:, head] + quat_rotate(rot[:, head], skel.joints[head].bone_end)
    return out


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
