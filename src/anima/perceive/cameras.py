"""Cameras: projection, and the recovery of HumanEva-I's cameras from its 3D <-> 2D pairs.

Model (OpenCV convention, the one of :mod:`anima.glamr.geometry`): world-to-camera ``x_c = R X + t`` (x right,
y down, z forward), normalized coordinates ``(a, b) = (x_c / z_c, y_c / z_c)``, radial distortion
``d = 1 + k1 r^2 + k2 r^4`` with ``r^2 = a^2 + b^2``, pixels ``u = fx d a + cx``, ``v = fy d b + cy`` (no skew).

Recovery of one (subject, camera) (:func:`fit_camera`), from the ``Train`` takes only (the ``Validate``
takes are the held-out check of the fit):

1. **DLT**: the 3 x 4 matrix ``P`` with ``[u, v, 1] ~ P [X, 1]`` from the 2n x 12 homogeneous system
   (Hartley-normalized points), its null vector by SVD; ``P = K [R | t]`` by RQ decomposition (signs fixed
   so that ``K`` has a positive diagonal and ``det R = 1``).
2. **Refinement**: ``scipy.optimize.least_squares`` (Levenberg-Marquardt) of the pixel residuals over
   ``(fx, fy, cx, cy, rotation vector, t)`` and, for the full model, ``(k1, k2)``. The radial terms lower
   the error about five-fold on HumanEva (docs/results/perceive.md), so the full model is the one used.

The fitted cameras are cached as JSON (atomic write) beside the SHA-256 of both data files, so a changed
data file refits.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.spatial.transform import Rotation

from anima.atomic import atomic_write_text
from anima.errors import MalformedFileError

CACHE_FORMAT = "anima.perceive.cameras/1"
FIT_POINTS = 20000  # 3D <-> 2D pairs per camera used in the fit (a seeded subsample of the Train frames)
UNDISTORT_ITERATIONS = 8


@dataclasses.dataclass(frozen=True)
class Camera:
    """A calibrated camera (module docstring): intrinsics ``K [3, 3]``, world-to-camera ``R [3, 3]``, ``t [3]``
    (meters), radial distortion ``dist [2]`` = (k1, k2), image ``size`` (w, h) px."""

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    dist: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    size: tuple[int, int] = (640, 480)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points ``[..., 3]`` -> camera coordinates ``[..., 3]``."""
        return points @ self.R.T + self.t

    def to_world(self, points_cam: np.ndarray) -> np.ndarray:
        """Camera coordinates ``[..., 3]`` -> world points ``[..., 3]``."""
        return (points_cam - self.t) @ self.R

    @property
    def center(self) -> np.ndarray:
        """The camera's position in the world, ``-R^T t``."""
        return -self.R.T @ self.t

    def distort(self, ab: np.ndarray) -> np.ndarray:
        r2 = (ab**2).sum(-1, keepdims=True)
        return ab * (1.0 + self.dist[0] * r2 + self.dist[1] * r2**2)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels ``[..., 2]`` of world points ``[..., 3]`` (points behind the camera are not special-cased)."""
        cam = self.to_camera(points)
        ab = self.distort(cam[..., :2] / cam[..., 2:3])
        return ab * np.array([self.K[0, 0], self.K[1, 1]]) + self.K[:2, 2]

    def normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted normalized coordinates ``[..., 2]`` (``x_c / z_c``, ``y_c / z_c``) of pixels ``[..., 2]``:
        the inverse of :meth:`project` up to depth (fixed-point undistortion)."""
        distorted = (pixels - self.K[:2, 2]) / np.array([self.K[0, 0], self.K[1, 1]])
        ab = distorted.copy()
        for _ in range(UNDISTORT_ITERATIONS if np.any(self.dist) else 0):
            r2 = (ab**2).sum(-1, keepdims=True)
            ab = distorted / (1.0 + self.dist[0] * r2 + self.dist[1] * r2**2)
        return ab

    def to_dict(self) -> dict[str, Any]:
        return {"K": self.K.tolist(), "R": self.R.tolist(), "t": self.t.tolist(), "dist": self.dist.tolist(),
                "size": list(self.size)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Camera:
        return cls(np.array(d["K"], float), np.array(d["R"], float), np.array(d["t"], float),
                   np.array(d["dist"], float), tuple(d["size"]))


# ------------------------------------------------------------------------------------------------ fitting
def _hartley(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``[n, d]`` moved to mean 0 and mean distance ``sqrt(d)``, and the ``(d+1) x (d+1)`` transform."""
    d = points.shape[1]
    mean = points.mean(0)
    scale = np.sqrt(d) / np.linalg.norm(points - mean, axis=1).mean()
    transform = np.eye(d + 1)
    transform[:d, :d] *= scale
    transform[:d, d] = -scale * mean
    return (points - mean) * scale, transform


def dlt(world: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """The projection matrix ``P [3, 4]`` (scale arbitrary) of ``n >= 6`` pairs ``world [n, 3]``, ``pixels [n, 2]``."""
    if len(world) < 6:
        raise ValueError(f"DLT needs at least 6 point pairs, got {len(world)}")
    xn, tx = _hartley(pixels)
    wn, tw = _hartley(world)
    wh = np.c_[wn, np.ones(len(wn))]
    system = np.zeros((2 * len(wn), 12))
    system[0::2, 0:4] = wh
    system[0::2, 8:12] = -xn[:, :1] * wh
    system[1::2, 4:8] = wh
    system[1::2, 8:12] = -xn[:, 1:2] * wh
    p = np.linalg.svd(system, full_matrices=False)[2][-1].reshape(3, 4)
    return np.linalg.inv(tx) @ p @ tw


def decompose_projection(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P = s K [R | t]`` -> ``(K, R, t)`` with a positive diagonal ``K`` (``K[2, 2] = 1``) and ``det R = +1``."""
    k, r = scipy.linalg.rq(p[:, :3])
    signs = np.diag(np.sign(np.diag(k)))
    k, r = k @ signs, signs @ r
    t = np.linalg.solve(k, p[:, 3])
    if np.linalg.det(r) < 0:  # P is known up to sign
        r, t = -r, -t
    return k / k[2, 2], r, t


def _camera_of(params: np.ndarray, size: tuple[int, int]) -> Camera:
    fx, fy, cx, cy = params[:4]
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    dist = np.zeros(2)
    dist[: len(params) - 10] = params[10:]
    return Camera(k, Rotation.from_rotvec(params[4:7]).as_matrix(), params[7:10].copy(), dist, size)


def refine(camera: Camera, world: np.ndarray, pixels: np.ndarray, distortion: bool) -> Camera:
    """Least-squares refinement of ``camera`` on the pixel residuals (module docstring, step 2)."""
    k = camera.K
    start = [k[0, 0], k[1, 1], k[0, 2], k[1, 2], *Rotation.from_matrix(camera.R).as_rotvec(), *camera.t]
    start += list(camera.dist) if distortion else []

    def residuals(params: np.ndarray) -> np.ndarray:
        return (_camera_of(params, camera.size).project(world) - pixels).ravel()

    return _camera_of(scipy.optimize.least_squares(residuals, np.array(start), method="lm").x, camera.size)


def reprojection_error_px(camera: Camera, world: np.ndarray, pixels: np.ndarray) -> float:
    """Mean Euclidean pixel distance between ``camera.project(world)`` and ``pixels``."""
    return float(np.linalg.norm(camera.project(world) - pixels, axis=-1).mean())


def fit_camera(world: np.ndarray, pixels: np.ndarray, size: tuple[int, int], distortion: bool = True,
               seed: int = 0) -> Camera:
    """DLT then refinement on a seeded subsample of ``FIT_POINTS`` pairs of ``world [n, 3]``, ``pixels [n, 2]``."""
    pick = np.random.default_rng(seed).permutation(len(world))[:FIT_POINTS]
    k, r, t = decompose_projection(dlt(world[pick], pixels[pick]))
    k[0, 1] = 0.0  # the model has no skew; DLT's small skew is noise
    return refine(Camera(k, r, t, np.zeros(2), size), world[pick], pixels[pick], distortion)


# ------------------------------------------------------------------------------------------------ HumanEva
def _pairs(takes: list, camera: int) -> tuple[np.ndarray, np.ndarray]:
    world = np.concatenate([t.joints.reshape(-1, 3) for t in takes])
    pixels = np.concatenate([t.keypoints[camera].reshape(-1, 2) for t in takes])
    return world, pixels


def fit_humaneva_cameras(takes: list) -> dict[str, Any]:
    """Cameras of every (subject, camera) fitted on the ``Train`` takes, with the reprojection errors (px) of
    the pinhole-only and the full model on the Train (fit) and Validate (held-out) takes.

    Returns ``{"cameras": {"S1/C1": camera dict}, "errors": {"S1/C1": {"pinhole_train": .., ...}}}``.
    """
    from anima.perceive.humaneva import IMAGE_SIZE, NUM_CAMERAS, SUBJECTS

    cameras, errors = {}, {}
    for subject in SUBJECTS:
        fit_takes = [t for t in takes if t.subject == subject and t.partition == "Train"]
        check_takes = [t for t in takes if t.subject == subject and t.partition == "Validate"]
        for c in range(NUM_CAMERAS):
            name = f"{subject}/C{c + 1}"
            world, pixels = _pairs(fit_takes, c)
            held_world, held_pixels = _pairs(check_takes, c)
            row = {}
            for model, distortion in (("pinhole", False), ("full", True)):
                cam = fit_camera(world, pixels, IMAGE_SIZE, distortion)
                row[f"{model}_train"] = reprojection_error_px(cam, world, pixels)
                row[f"{model}_validate"] = reprojection_error_px(cam, held_world, held_pixels)
            cameras[name], errors[name] = cam.to_dict(), row
    return {"cameras": cameras, "errors": errors}


def _digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.read_bytes())
    return h.hexdigest()


def default_cache_path() -> Path:
    import os

    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "anima" / "perceive" / "humaneva_cameras.json"


def humaneva_cameras(folder: str | Path | None = None, cache: str | Path | None = None,
                     refit: bool = False) -> dict[str, Any]:
    """The fitted HumanEva cameras (``fit_humaneva_cameras``'s dict with :class:`Camera` objects), from the cache
    when it matches the data files, else fitted (about a minute of CPU) and cached."""
    from anima.perceive.humaneva import FILE_2D, FILE_3D, FOLDER, read_takes

    if folder is None:
        from anima.paths import require_data

        folder = require_data(*FOLDER)
    folder = Path(folder)
    cache = Path(cache) if cache is not None else default_cache_path()
    digest = _digest([folder / FILE_3D, folder / FILE_2D])
    fitted = None
    if cache.is_file() and not refit:
        try:
            saved = json.loads(cache.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise MalformedFileError(cache, f"unreadable camera cache ({exc}); delete it to refit") from exc
        if saved.get("format") == CACHE_FORMAT and saved.get("data_sha256") == digest:
            fitted = saved
    if fitted is None:
        fitted = {"format": CACHE_FORMAT, "data_sha256": digest, **fit_humaneva_cameras(read_takes(folder))}
        atomic_write_text(cache, json.dumps(fitted, indent=1))
    return {**fitted, "cameras": {k: Camera.from_dict(v) for k, v in fitted["cameras"].items()}}
