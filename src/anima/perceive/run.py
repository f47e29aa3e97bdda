"""``anima perceive run KEYPOINTS.npz``: a user's own 2D keypoints -> world 3D joints, a video, metrics.

**Input npz** (validated by :func:`read_keypoints`, every error names the file and the key):

| key | shape | meaning |
|---|---|---|
| ``keypoints_2d`` | [T, 15, 2] | pixels, HumanEva-15 joint order (``anima.perceive.humaneva.JOINTS``), finite |
| ``confidence`` | [T, 15] | optional, in [0, 1] (default 1); 0 marks a joint the detector did not find |
| ``K`` | [3, 3] | intrinsics: positive focal lengths, last row (0, 0, 1); no distortion |
| ``R``, ``t`` | [3, 3], [3] | world-to-camera rotation (det +1) and translation (m); world Z up, ground z = 0 |
| ``fps`` | scalar | frame rate (> 0); KinPose runs at 60 Hz, other rates are resampled in and out |
| ``gt_3d`` | [T, 15, 3] | optional world ground truth (m): ``--json`` then prints the metrics of ``eval`` |

Resampling (``fps`` != 60): keypoints are interpolated linearly in time; a resampled joint's confidence is
the smaller of its two neighbours' (so a dropped joint stays dropped); the 60 Hz estimate is sampled back
at the input frames the same way.
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from anima.errors import MalformedFileError
from anima.perceive.cameras import Camera
from anima.perceive.humaneva import FPS, NUM_JOINTS, PARENTS

ROTATION_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class KeypointInput:
    """A validated input file (module docstring)."""

    keypoints: np.ndarray
    confidence: np.ndarray
    camera: Camera
    fps: float
    gt: np.ndarray | None


def _array(path: Path, f: Any, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
    if key not in f:
        raise MalformedFileError(path, f"missing key {key!r} (keys: {sorted(f.files)})")
    a = np.asarray(f[key], dtype=np.float64)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape, strict=True)):
        want = "[" + ", ".join("T" if s is None else str(s) for s in shape) + "]"
        raise MalformedFileError(path, f"{key}: expected shape {want}, got {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise MalformedFileError(path, f"{key}: non-finite value (NaN/inf) at index {np.argwhere(~np.isfinite(a))[0]}")
    return a


def _check_camera(path: Path, k: np.ndarray, r: np.ndarray) -> None:
    if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0.0, 0.0, 1.0]):
        raise MalformedFileError(path, f"K: need positive focal lengths and last row (0, 0, 1), got {k.tolist()}")
    if not np.allclose(r @ r.T, np.eye(3), atol=ROTATION_TOLERANCE) or np.linalg.det(r) < 0:
        raise MalformedFileError(path, "R: not a rotation (R R^T != I or det R < 0); R is world-to-camera")


def read_keypoints(path: str | Path) -> KeypointInput:
    """Read and validate a keypoint file (module docstring)."""
    path = Path(path)
    try:
        f = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise MalformedFileError(path, f"not a readable npz: {exc}") from exc
    with f:
        kp = _array(path, f, "keypoints_2d", (None, NUM_JOINTS, 2))
        t = len(kp)
        if t == 0:
            raise MalformedFileError(path, "keypoints_2d: no frames")
        conf = _array(path, f, "confidence", (t, NUM_JOINTS)) if "confidence" in f else np.ones((t, NUM_JOINTS))
        if conf.min() < 0 or conf.max() > 1:
            raise MalformedFileError(path, f"confidence: values must lie in [0, 1], got [{conf.min()}, {conf.max()}]")
        k, r = _array(path, f, "K", (3, 3)), _array(path, f, "R", (3, 3))
        trans = _array(path, f, "t", (3,))
        _check_camera(path, k, r)
        fps = _array(path, f, "fps", ())
        if fps <= 0:
            raise MalformedFileError(path, f"fps: must be > 0, got {float(fps)}")
        gt = _array(path, f, "gt_3d", (t, NUM_JOINTS, 3)) if "gt_3d" in f else None
    size = (round(float(2 * k[0, 2])), round(float(2 * k[1, 2])))  # the principal point at the image centre
    return KeypointInput(kp, conf, Camera(k, r, trans, np.zeros(2), size), float(fps), gt)


def resample(values: np.ndarray, fps_in: float, fps_out: float, confidence: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """``values [T, ...]`` at ``fps_in`` -> at ``fps_out`` over the same duration (module docstring)."""
    if abs(fps_in - fps_out) < 1e-6 * fps_out:
        return values, confidence
    t_in = len(values)
    times = np.arange(int(np.floor((t_in - 1) * fps_out / fps_in)) + 1) * fps_in / fps_out
    lo = np.minimum(np.floor(times).astype(int), t_in - 1)
    hi = np.minimum(lo + 1, t_in - 1)
    w = (times - lo).reshape(-1, *([1] * (values.ndim - 1)))
    out = (1 - w) * values[lo] + w * values[hi]
    return out, None if confidence is None else np.minimum(confidence[lo], confidence[hi])


def estimate(model, data: KeypointInput) -> np.ndarray:
    """World joints ``[T, 15, 3]`` at the input's frames."""
    from anima.perceive.lifter import estimate_world

    kp, conf = resample(data.keypoints, data.fps, FPS, data.confidence)
    joints = estimate_world(model, kp, conf, data.camera)
    back, _ = resample(joints, FPS, data.fps)
    return back[: len(data.keypoints)] if len(back) >= len(data.keypoints) else np.concatenate(
        [back, np.repeat(back[-1:], len(data.keypoints) - len(back), axis=0)])


def skeleton_frames(data: KeypointInput, joints: np.ndarray, title: str):
    """RGB frames of the input camera's view (``2 (cx, cy)`` px, rounded up to a multiple of 8): the input
    keypoints (green dots; confidence 0 not drawn), the estimate reprojected (blue bones) and, when given,
    the ground truth reprojected (grey bones)."""
    from PIL import Image, ImageDraw

    from anima.render import caption

    w, h = (-(-side // 8) * 8 for side in data.camera.size)  # the codec's 8 px blocks: no resizing
    est = data.camera.project(joints)
    gt = data.camera.project(data.gt) if data.gt is not None else None
    for t in range(len(joints)):
        image = Image.new("RGB", (w, h), (245, 245, 245))
        draw = ImageDraw.Draw(image)
        for bones, color in ((gt, (150, 150, 150)), (est, (30, 90, 200))):
            if bones is None:
                continue
            for j, p in enumerate(PARENTS):
                if p >= 0:
                    draw.line([tuple(bones[t, j]), tuple(bones[t, p])], fill=color, width=3)
        for (u, v), c in zip(data.keypoints[t], data.confidence[t], strict=True):
            if c > 0:
                draw.ellipse([u - 3, v - 3, u + 3, v + 3], fill=(40, 170, 60))
        yield caption(np.asarray(image), f"{title}  frame {t + 1}/{len(joints)}")


def tracked_video_frames(tracker, data: KeypointInput, seq, title: str):
    """``perceive run --model tracked``: per tracked frame (30 Hz), the simulated humanoid from the input
    camera (left; a red bar under a frame where it was reset onto the estimate) beside the kinematic
    estimate's skeleton (right, :func:`skeleton_frames`), both with the input keypoints."""
    from anima.perceive.tracked import humanoid_frames
    from anima.render import caption

    kp, conf = resample(data.keypoints, data.fps, tracker.fps, data.confidence)
    gt = None if data.gt is None else resample(data.gt, data.fps, tracker.fps)[0]
    at_rate = dataclasses.replace(data, keypoints=kp, confidence=conf, gt=gt, fps=tracker.fps)
    size = tuple(-(-side // 8) * 8 for side in data.camera.size)
    left = humanoid_frames(tracker, seq, data.camera, size, (kp, conf))
    right = skeleton_frames(at_rate, seq.kinematic, "KinPose (kinematic estimate)")
    for t, (sim, kin) in enumerate(zip(left, right, strict=False)):
        yield caption(np.concatenate([sim, kin], axis=1), f"{title}  frame {t + 1}/{seq.num_frames}")


def run_metrics(joints: np.ndarray, gt: np.ndarray, sole_m: float) -> dict[str, float]:
    """The metrics of ``perceive eval`` for one sequence (``anima.perceive.evaluate.sequence_metrics``)."""
    from anima.perceive.evaluate import sequence_metrics

    return {k: v for k, (v, _) in sequence_metrics(joints, gt, sole_m).items()}


def write_poses(path: str | Path, joints: np.ndarray, fps: float) -> None:
    """``--out-npz``: ``joints_3d [T, 15, 3]`` (world, m, HumanEva-15 order) and ``fps``, written atomically."""
    from anima.atomic import atomic_path

    with atomic_path(path) as tmp:
        np.savez(tmp, joints_3d=joints.astype(np.float32), fps=np.float64(fps))
