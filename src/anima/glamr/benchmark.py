"""The dynamic-camera benchmark: mocap clips -> sequences a per-frame pose estimator would see.

``make_sequence(motion, rng, cfg)`` turns one clip (resampled to ``cfg.fps``) into a :class:`Sequence`:

1. **Camera** (OpenCV convention, world-to-camera ``R, t``; intrinsics ``K`` fixed, focal ``cfg.focal`` px,
   principal point at the image centre of a ``cfg.image_size`` image). One of three trajectories, chosen
   at random per clip, each built from the root path smoothed with a Gaussian of ``cfg.smooth_s``:
   - ``walk-along``: the camera travels beside the person at distance ``d`` and height ``h``, its bearing
     drifting slowly (a smoothed random walk of ``cfg.bearing_drift`` rad/s);
   - ``orbit``: the camera circles the smoothed root at distance ``d``, ``0.2-0.5`` rad/s either way;
   - ``pan``: the camera stands still at distance ``d`` from the clip's mean root and turns to follow it.
   All three aim at the smoothed root plus hand-held jitter: ``cfg.jitter_m`` (m, smoothed over 0.3 s) on the
   camera position and aim point. ``d ~ U(cfg.distance)``, ``h ~ U(cfg.height)``.
2. **Crop window** (digest §6.3, Dynamic Human3.6M): a ``cfg.crop`` (w, h) px window centred on the
   person's 2D box plus a horizontal sinusoid (amplitude ``cfg.crop_amplitude`` px, period
   ``cfg.crop_period`` frames, random phase), clamped to the image. A frame is **visible** iff >= 80 % of the
   box area (the box of the 17 joints, grown by ``cfg.box_margin`` of its size) and >= 15 of the 17 joints
   lie inside the window, and the person is in front of the camera.
3. **Long occlusions**: ``Poisson(T / cfg.occlusion_every) + 1`` spans of ``U[5, 200]`` frames (at most a third
   of the clip) are hidden on top of the crop rule.
4. **Camera-frame estimates** (what an HMR network gives), on visible frames only (NaN elsewhere): the ground
   truth in the camera frame with a root rotation error ``N(0, cfg.rot_noise_deg)`` per axis, a root
   translation error ``N(0, cfg.trans_noise_m)`` per axis, a depth-scale error (the translation scaled by
   ``exp(N(0, cfg.depth_scale_sigma))`` per clip times ``1 + N(0, cfg.depth_jitter)`` per frame: scaling along
   the ray keeps the 2D projection, the monocular ambiguity), and hinge-angle noise ``N(0, cfg.pose_noise_deg)``.
5. **2D keypoints** of the 17 joints: projection + ``N(0, cfg.kp_noise_px)`` px, confidence ``U(0.5, 1)``; a
   fraction ``cfg.kp_outlier_rate`` are outliers (+``N(0, 30)`` px, confidence ``U(0, 0.3)``); joints outside
   the window and all joints of invisible frames have confidence 0.

The generator is deterministic: each clip draws from ``numpy.random.default_rng([seed, crc32(name)])``.

**npz schema** (``SCHEMA_VERSION``; one file per clip, ``T`` frames, ``D`` hinge DoFs, ``J`` skeleton joints):

| key | shape | meaning |
|---|---|---|
| ``schema``, ``clip``, ``camera_kind`` | str | schema version, clip name, camera trajectory kind |
| ``fps``, ``seed`` | scalar | frame rate (Hz), generator seed |
| ``image_size`` | [2] | full image (w, h) px |
| ``intrinsics`` | [3, 3] | ``K`` (px) |
| ``cam_rot``, ``cam_trans`` | [T, 3, 3], [T, 3] | true world-to-camera extrinsics |
| ``crop`` | [T, 4] | window (x0, y0, x1, y1) px |
| ``in_crop``, ``span_occluded`` | [T] bool | crop rule passed; inside a long occlusion |
| ``visible`` | [T] bool | ``in_crop and not span_occluded`` |
| ``gt_root_pos``, ``gt_root_quat``, ``gt_angles`` | [T, 3], [T, 4], [T, D] | world ground truth (m, wxyz, rad) |
| ``gt_joints`` | [T, 17, 3] | world positions of the 17 evaluation joints (m) |
| ``est_root_pos``, ``est_root_quat``, ``est_angles`` | [T, 3], [T, 4], [T, D] | camera-frame estimates (NaN: hidden) |
| ``kp2d``, ``kp2d_conf`` | [T, 17, 2], [T, 17] | keypoints (px, full image) and confidences |
| ``skel_*`` | per joint | the clip's skeleton (see :func:`skeleton_arrays`) |
| ``eval_joints`` | [17] int | indices of the 17 evaluation joints in the skeleton (names in ``EVAL_JOINTS``) |
"""

from __future__ import annotations

import dataclasses
import zlib
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from anima.errors import MalformedFileError
from anima.glamr.config import BenchmarkConfig
from anima.glamr.geometry import look_at, project
from anima.motion import Joint, Motion, Skeleton
from anima.motion.rotations import quat_mul, quat_normalize, rotvec_to_quat

SCHEMA_VERSION = "anima.glamr.sequence/1"
EVAL_JOINTS = ("root", "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot", "lowerback", "thorax",
               "lowerneck", "head", "lhumerus", "lradius", "lwrist", "rhumerus", "rradius", "rwrist")
CAMERA_KINDS = ("walk-along", "orbit", "pan")
MIN_VISIBLE_JOINTS = 15
MIN_BOX_FRACTION = 0.8


@dataclasses.dataclass(frozen=True)
class Sequence:
    """One benchmark sequence: the npz arrays by schema key, plus the skeleton rebuilt from them."""

    arrays: dict[str, np.ndarray]
    skeleton: Skeleton

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def name(self) -> str:
        return str(self.arrays["clip"])

    @property
    def num_frames(self) -> int:
        return len(self.arrays["visible"])

    @property
    def fps(self) -> float:
        return float(self.arrays["fps"])

    def motion(self, root_pos: np.ndarray, root_quat: np.ndarray, angles: np.ndarray) -> Motion:
        return Motion(self.skeleton, self.fps, root_pos, root_quat, angles, name=self.name)

    def eval_joints(self, root_pos: np.ndarray, root_quat: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """World positions ``[T, 17, 3]`` of the evaluation joints for a root path and hinge angles."""
        return self.motion(root_pos, root_quat, angles).global_positions()[:, self["eval_joints"]]


# --------------------------------------------------------------------------------------------- cameras
def _smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    return gaussian_filter1d(x, sigma_frames, axis=0, mode="nearest")


def camera_path(kind: str, root: np.ndarray, rng: np.random.Generator, cfg: BenchmarkConfig
                ) -> tuple[np.ndarray, np.ndarray]:
    """Camera eye ``[T, 3]`` and aim point ``[T, 3]`` of one trajectory kind around a root path ``[T, 3]``."""
    t = len(root)
    dt = 1.0 / cfg.fps
    center = _smooth(root, cfg.smooth_s * cfg.fps)
    dist = rng.uniform(*cfg.distance)
    height = rng.uniform(*cfg.height)
    bearing0 = rng.uniform(-np.pi, np.pi)
    if kind == "walk-along":
        walk = np.cumsum(rng.normal(0.0, cfg.bearing_drift * np.sqrt(dt), t))
        bearing = bearing0 + _smooth(walk, cfg.fps)
        eye_xy = center[:, :2] + dist * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    elif kind == "orbit":
        rate = rng.uniform(0.2, 0.5) * rng.choice([-1.0, 1.0])
        bearing = bearing0 + rate * dt * np.arange(t)
        eye_xy = center[:, :2] + dist * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    elif kind == "pan":
        mean = center[:, :2].mean(0)
        eye_xy = np.broadcast_to(mean + dist * np.array([np.cos(bearing0), np.sin(bearing0)]), (t, 2))
    else:
        raise ValueError(f"unknown camera kind {kind!r}; valid: {', '.join(CAMERA_KINDS)}")
    eye = np.concatenate([eye_xy, np.full((t, 1), height)], axis=1)
    jitter_sigma = 0.3 * cfg.fps

    def jitter() -> np.ndarray:
        raw = _smooth(rng.normal(0.0, 1.0, (t, 3)), jitter_sigma)
        return cfg.jitter_m * raw / max(raw.std(), 1e-9)

    return eye + jitter(), center + jitter()


# ------------------------------------------------------------------------------------------ visibility
def joint_box(kp: np.ndarray, margin: float) -> np.ndarray:
    """Boxes ``[T, 4]`` (x0, y0, x1, y1) around keypoints ``[T, N, 2]``, grown by ``margin`` of their size."""
    lo, hi = kp.min(axis=1), kp.max(axis=1)
    grow = margin * (hi - lo) / 2
    return np.concatenate([lo - grow, hi + grow], axis=1)


def crop_windows(box: np.ndarray, rng: np.random.Generator, cfg: BenchmarkConfig) -> np.ndarray:
    """Crop windows ``[T, 4]``: box centre + horizontal sinusoid, clamped to the image (module docstring)."""
    (w, h), (cw, ch) = cfg.image_size, cfg.crop
    t = np.arange(len(box))
    phase = rng.uniform(0, 2 * np.pi)
    cx = (box[:, 0] + box[:, 2]) / 2 + cfg.crop_amplitude * np.sin(2 * np.pi * t / cfg.crop_period + phase)
    cy = (box[:, 1] + box[:, 3]) / 2
    cx = np.clip(np.nan_to_num(cx, nan=w / 2), cw / 2, w - cw / 2)
    cy = np.clip(np.nan_to_num(cy, nan=h / 2), ch / 2, h - ch / 2)
    return np.stack([cx - cw / 2, cy - ch / 2, cx + cw / 2, cy + ch / 2], axis=1)


def inside(kp: np.ndarray, window: np.ndarray) -> np.ndarray:
    """``[T, N]`` bool: keypoints ``[T, N, 2]`` inside windows ``[T, 4]``."""
    w = window[:, None]
    return (kp[..., 0] >= w[..., 0]) & (kp[..., 0] <= w[..., 2]) & (kp[..., 1] >= w[..., 1]) & (kp[..., 1] <= w[..., 3])


def crop_visible(kp: np.ndarray, in_front: np.ndarray, window: np.ndarray, margin: float) -> np.ndarray:
    """The Dynamic-H36M rule: >= 80 % of the box area and >= 15 joints inside the window, in front of the camera."""
    box = joint_box(kp, margin)
    ix = np.clip(np.minimum(box[:, 2], window[:, 2]) - np.maximum(box[:, 0], window[:, 0]), 0, None)
    iy = np.clip(np.minimum(box[:, 3], window[:, 3]) - np.maximum(box[:, 1], window[:, 1]), 0, None)
    area = np.maximum((box[:, 2] - box[:, 0]) * (box[:, 3] - box[:, 1]), 1e-9)
    enough_box = ix * iy / area >= MIN_BOX_FRACTION
    enough_joints = inside(kp, window).sum(axis=1) >= MIN_VISIBLE_JOINTS
    return enough_box & enough_joints & in_front


def long_occlusions(t: int, rng: np.random.Generator, cfg: BenchmarkConfig) -> np.ndarray:
    """``[T]`` bool: random spans of ``U[5, 200]`` frames (each at most ``T // 3``)."""
    hidden = np.zeros(t, dtype=bool)
    lo, hi = cfg.occlusion_frames
    for _ in range(rng.poisson(t / cfg.occlusion_every) + 1):
        length = int(rng.integers(min(lo, t // 3), max(min(hi, t // 3), lo) + 1))
        start = int(rng.integers(0, max(t - length, 0) + 1))
        hidden[start : start + length] = True
    return hidden


# ------------------------------------------------------------------------------------------ estimates
def camera_frame_root(root_pos: np.ndarray, root_quat: np.ndarray, rot: np.ndarray, trans: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The root path seen from the cameras: positions ``R p + t`` and rotations ``R q``."""
    from anima.motion.rotations import matrix_to_quat

    pos = np.einsum("tij,tj->ti", rot, root_pos) + trans
    return pos, quat_normalize(quat_mul(matrix_to_quat(rot), root_quat))


def noisy_estimates(cam_pos: np.ndarray, cam_quat: np.ndarray, angles: np.ndarray, visible: np.ndarray,
                    rng: np.random.Generator, cfg: BenchmarkConfig) -> dict[str, np.ndarray]:
    """HMR-like camera-frame estimates (module docstring, item 4); NaN on invisible frames."""
    t = len(cam_pos)
    rot_err = rotvec_to_quat(rng.normal(0.0, np.deg2rad(cfg.rot_noise_deg), (t, 3)))
    quat = quat_normalize(quat_mul(rot_err, cam_quat))
    scale = np.exp(rng.normal(0.0, cfg.depth_scale_sigma)) * (1.0 + rng.normal(0.0, cfg.depth_jitter, t))
    pos = scale[:, None] * cam_pos + rng.normal(0.0, cfg.trans_noise_m, (t, 3))
    ang = angles + rng.normal(0.0, np.deg2rad(cfg.pose_noise_deg), angles.shape)
    hidden = ~visible
    pos[hidden], quat[hidden], ang[hidden] = np.nan, np.nan, np.nan
    return {"est_root_pos": pos, "est_root_quat": quat, "est_angles": ang}


def noisy_keypoints(kp: np.ndarray, window: np.ndarray, visible: np.ndarray, rng: np.random.Generator,
                    cfg: BenchmarkConfig) -> tuple[np.ndarray, np.ndarray]:
    """2D keypoints with noise, outliers and confidences (module docstring, item 5)."""
    noisy = kp + rng.normal(0.0, cfg.kp_noise_px, kp.shape)
    conf = rng.uniform(0.5, 1.0, kp.shape[:2])
    outlier = rng.random(kp.shape[:2]) < cfg.kp_outlier_rate
    noisy[outlier] += rng.normal(0.0, 30.0, (int(outlier.sum()), 2))
    conf[outlier] = rng.uniform(0.0, 0.3, int(outlier.sum()))
    conf[~inside(kp, window) | ~visible[:, None]] = 0.0
    return noisy, conf


# ------------------------------------------------------------------------------------------ sequences
def skeleton_arrays(skel: Skeleton) -> dict[str, np.ndarray]:
    """The skeleton as plain arrays (``skel_*`` keys of the schema)."""
    return {
        "skel_names": np.array(skel.names),
        "skel_parents": skel.parents,
        "skel_offsets": skel.offsets,
        "skel_rest_quats": skel.rest_quats,
        "skel_dof_axes": np.array([j.dof_axes for j in skel.joints]),
        "skel_limits": skel.dof_limits,
        "skel_bone_ends": np.stack([j.bone_end for j in skel.joints]),
        "skel_name": np.array(skel.name),
    }


def skeleton_from_arrays(a: dict[str, np.ndarray]) -> Skeleton:
    joints, start = [], 0
    limits = a["skel_limits"]
    for i, name in enumerate(a["skel_names"]):
        axes = str(a["skel_dof_axes"][i])
        joints.append(Joint(str(name), int(a["skel_parents"][i]), a["skel_offsets"][i], a["skel_rest_quats"][i],
                            axes, limits[start : start + len(axes)], a["skel_bone_ends"][i]))
        start += len(axes)
    return Skeleton(tuple(joints), name=str(a["skel_name"]))


def clip_rng(seed: int, name: str) -> np.random.Generator:
    """The per-clip generator: independent of clip order, fixed by (seed, name)."""
    return np.random.default_rng([seed, zlib.crc32(name.encode())])


def make_sequence(motion: Motion, seed: int, cfg: BenchmarkConfig) -> Sequence:
    """One benchmark sequence from a clip (module docstring); deterministic in ``(seed, motion.name)``."""
    if abs(motion.fps - cfg.fps) > 1e-6:
        motion = motion.resample(cfg.fps)
    rng = clip_rng(seed, motion.name)
    index = np.array([motion.skeleton.index(n) for n in EVAL_JOINTS])
    joints = motion.global_positions()[:, index]
    kind = CAMERA_KINDS[int(rng.integers(len(CAMERA_KINDS)))]
    eye, aim = camera_path(kind, motion.root_pos, rng, cfg)
    rot, trans = look_at(eye, aim)
    kp = project(joints, rot, trans, cfg.intrinsics)
    in_front = (np.einsum("tij,tnj->tni", rot, joints)[..., 2] + trans[:, None, 2] > 0.1).all(axis=1)
    window = crop_windows(joint_box(kp, cfg.box_margin), rng, cfg)
    in_crop = crop_visible(kp, in_front, window, cfg.box_margin)
    span = long_occlusions(motion.num_frames, rng, cfg)
    visible = in_crop & ~span
    cam_pos, cam_quat = camera_frame_root(motion.root_pos, motion.root_quat, rot, trans)
    kp_noisy, conf = noisy_keypoints(kp, window, visible, rng, cfg)
    arrays = {
        "schema": np.array(SCHEMA_VERSION), "clip": np.array(motion.name), "camera_kind": np.array(kind),
        "fps": np.array(cfg.fps), "seed": np.array(seed), "image_size": np.array(cfg.image_size),
        "intrinsics": cfg.intrinsics, "cam_rot": rot, "cam_trans": trans, "crop": window,
        "in_crop": in_crop, "span_occluded": span, "visible": visible,
        "gt_root_pos": motion.root_pos, "gt_root_quat": motion.root_quat, "gt_angles": motion.angles,
        "gt_joints": joints, "kp2d": kp_noisy, "kp2d_conf": conf, "eval_joints": index,
        **noisy_estimates(cam_pos, cam_quat, motion.angles, visible, rng, cfg),
        **skeleton_arrays(motion.skeleton),
    }
    arrays = {k: v.astype(np.float32) if v.dtype == np.float64 else v for k, v in arrays.items()}
    return Sequence(arrays, motion.skeleton)


# ------------------------------------------------------------------------------------------------- io
REQUIRED_KEYS = ("schema", "clip", "fps", "intrinsics", "cam_rot", "cam_trans", "visible", "gt_root_pos",
                 "gt_root_quat", "gt_angles", "gt_joints", "est_root_pos", "est_root_quat", "est_angles",
                 "kp2d", "kp2d_conf", "eval_joints", "skel_names")


def save_sequence(path: str | Path, seq: Sequence) -> None:
    """Write a sequence npz atomically."""
    from anima.atomic import atomic_path

    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **seq.arrays)


def load_sequence(path: str | Path) -> Sequence:
    """Read a sequence npz, checking its schema version, keys and frame counts."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError) as exc:
        raise MalformedFileError(path, f"not a readable npz: {exc}") from exc
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise MalformedFileError(path, f"missing keys {missing} (schema {SCHEMA_VERSION})")
    if str(arrays["schema"]) != SCHEMA_VERSION:
        raise MalformedFileError(path, f"schema {arrays['schema']!s} is not {SCHEMA_VERSION}")
    t = len(arrays["visible"])
    for key in ("gt_root_pos", "gt_angles", "est_angles", "kp2d", "cam_rot"):
        if len(arrays[key]) != t:
            raise MalformedFileError(path, f"{key} has {len(arrays[key])} frames, visible has {t}")
    try:
        skeleton = skeleton_from_arrays(arrays)
    except (KeyError, ValueError) as exc:
        raise MalformedFileError(path, f"bad skeleton arrays: {exc}") from exc
    return Sequence(arrays, skeleton)


def load_split(folder: str | Path) -> list[Sequence]:
    """Every ``*.npz`` sequence in a folder, sorted by name."""
    files = sorted(Path(folder).glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"{folder}: no sequence .npz files (make them with `anima glamr make-data`)")
    return [load_sequence(f) for f in files]


def clip_paths(sources: list[str | Path]) -> list[Path]:
    """AMC/BVH clips from list files (one path per line, relative to the list) and folders (searched deeply)."""
    out: list[Path] = []
    for src in map(Path, sources):
        if src.is_dir():
            out.extend(sorted(p for p in src.rglob("*") if p.suffix.lower() in (".amc", ".bvh")))
        elif src.suffix.lower() in (".amc", ".bvh"):
            out.append(src)
        elif src.is_file():
            for n, line in enumerate(src.read_text().splitlines(), start=1):
                if line.strip() and not line.startswith("#"):
                    clip = (src.parent / line.strip()).resolve()
                    if not clip.is_file():
                        raise MalformedFileError(src, f"listed clip {line.strip()!r} does not exist", line=n)
                    out.append(clip)
        else:
            raise FileNotFoundError(f"{src}: no such clip, list or folder")
    return out


def make_dataset(sources: list[str | Path], out_dir: str | Path, seed: int = 0,
                 cfg: BenchmarkConfig | None = None) -> list[Path]:
    """``anima glamr make-data``: one npz per clip in ``out_dir`` plus ``index.json`` (config, clips, counts)."""
    import json

    from anima.atomic import atomic_write_text
    from anima.config import config_to_dict
    from anima.motion import load_motion

    cfg = cfg or BenchmarkConfig()
    out_dir = Path(out_dir)
    written, skipped, rows = [], [], []
    for clip in clip_paths(sources):
        motion = load_motion(clip).resample(cfg.fps)
        if motion.num_frames < cfg.min_frames:
            skipped.append(clip.stem)
            continue
        seq = make_sequence(dataclasses.replace(motion, name=clip.stem), seed, cfg)
        path = out_dir / f"{clip.stem}.npz"
        save_sequence(path, seq)
        written.append(path)
        rows.append({"clip": clip.stem, "frames": seq.num_frames, "visible": int(seq["visible"].sum()),
                     "camera": str(seq["camera_kind"])})
    index = {"schema": SCHEMA_VERSION, "seed": seed, "config": config_to_dict(cfg), "sequences": rows,
             "skipped_short": skipped}
    atomic_write_text(out_dir / "index.json", json.dumps(index, indent=1))
    return written
