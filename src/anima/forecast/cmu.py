"""CMU mocap (iClone BVH retargets, ``mocap/cmu_bvh_iclone``) as a forecasting dataset.

- Reader: :func:`anima.motion.load_motion` (meters, Z up), resampled from 60 to 30 fps (the rate of the
  dual-policy controller that reuses the CVAE; it also halves the decoding cost).
- Joints: 17 body joints of the 100-joint CC_Base rig (an H36M-like set: hip root, 3 per leg, spine, chest,
  neck, head, 3 per arm); twist, share, face, finger and toe bones are dropped. Each kept joint's parent is
  its nearest kept ancestor in the rig.
- Windows: 15 observed (0.5 s) + 30 predicted (1 s) frames; pose vectors root-relative, root removed (V = 48).
- Split by clip: the clips sorted by name, every 5th one (index 4, 9, ...) is a test clip, the rest train.
  Test windows start every 15 frames, as in the HumanEva-I protocol.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.forecast.data import DatasetSpec, MotionData, build_motion_data, check_positions, pose_vectors

CMU_DIR = ("mocap", "cmu_bvh_iclone", "subjects")
CMU_FPS = 30.0
CMU_JOINTS = (
    ("hip", "CC_Base_Hip"),
    ("rhip", "CC_Base_R_Thigh"),
    ("rkne", "CC_Base_R_Calf"),
    ("rank", "CC_Base_R_Foot"),
    ("lhip", "CC_Base_L_Thigh"),
    ("lkne", "CC_Base_L_Calf"),
    ("lank", "CC_Base_L_Foot"),
    ("spine", "CC_Base_Spine01"),
    ("thorax", "CC_Base_Spine02"),
    ("neck", "CC_Base_NeckTwist01"),
    ("head", "CC_Base_Head"),
    ("lsho", "CC_Base_L_Upperarm"),
    ("lelb", "CC_Base_L_Forearm"),
    ("lwri", "CC_Base_L_Hand"),
    ("rsho", "CC_Base_R_Upperarm"),
    ("relb", "CC_Base_R_Forearm"),
    ("rwri", "CC_Base_R_Hand"),
)
TEST_EVERY = 5


def subset_parents(names: list[str], parents: list[int], keep: list[str]) -> tuple[list[int], tuple[int, ...]]:
    """Indices of ``keep`` in the rig and their parents inside the subset (nearest kept ancestor, root -1)."""
    pos = {n: i for i, n in enumerate(names)}
    missing = [k for k in keep if k not in pos]
    if missing:
        raise KeyError(f"joints {missing} not in the skeleton")
    idx = [pos[k] for k in keep]
    where = {j: i for i, j in enumerate(idx)}
    out = []
    for j in idx:
        p = int(parents[j])
        while p >= 0 and p not in where:
            p = int(parents[p])
        out.append(where.get(p, -1))
    return idx, tuple(out)


def cmu_spec(parents: tuple[int, ...]) -> DatasetSpec:
    return DatasetSpec("cmu", CMU_FPS, 15, 30, tuple(n for n, _ in CMU_JOINTS), parents)


def clip_joints(path: Path) -> tuple[np.ndarray, tuple[int, ...]]:
    """``[T, 17, 3]`` joint positions at 30 fps (meters, Z up) of one BVH clip, and the subset parents."""
    from anima.motion import load_motion

    motion = load_motion(path)
    try:
        idx, parents = subset_parents(list(motion.joint_names), list(motion.parents), [r for _, r in CMU_JOINTS])
    except KeyError as exc:
        raise MalformedFileError(path, f"not a CC_Base rig: {exc}") from exc
    if abs(motion.fps - CMU_FPS) > 1e-6:
        motion = motion.resample(CMU_FPS)
    pos = motion.global_positions()[:, idx]
    return check_positions(path, path.stem, pos, len(CMU_JOINTS)).astype(np.float32), parents


def _cache_file(clips: list[Path]) -> Path:
    """A per-user cache of the extracted joints (outside the repository: derived data is never committed)."""
    import hashlib
    import os

    key = hashlib.sha256(repr([(str(c), c.stat().st_size, c.stat().st_mtime_ns) for c in clips]).encode())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "anima" / "forecast"
    return base / f"cmu_joints_{key.hexdigest()[:16]}.npz"


def load_cmu(root: str | Path | None = None, cache: bool = True) -> MotionData:
    """The CMU iClone clips as :class:`MotionData` (module docstring for the protocol).

    Reading 61 BVH files takes a while; with ``cache`` the 30 fps joint arrays are kept in
    ``~/.cache/anima/forecast`` keyed by the files' names, sizes and times.
    """
    if root is None:
        from anima.paths import require_data

        root = require_data(*CMU_DIR)
    clips = sorted(Path(root).glob("*/*.bvh"))
    if not clips:
        raise FileNotFoundError(f"{root}: no BVH clips")
    cache_path = _cache_file(clips) if cache else None
    joints: dict[str, np.ndarray] = {}
    parents: tuple[int, ...] = ()
    if cache_path is not None and cache_path.is_file():
        with np.load(cache_path) as f:
            parents = tuple(int(p) for p in f["__parents__"])
            joints = {c.stem: f[c.stem] for c in clips}
    else:
        for clip in clips:
            joints[clip.stem], parents = clip_joints(clip)
        if cache_path is not None:
            from anima.atomic import atomic_path

            with atomic_path(cache_path) as tmp:
                np.savez(tmp, __parents__=np.array(parents), **joints)
    train, test = {}, {}
    for i, clip in enumerate(clips):
        (test if i % TEST_EVERY == TEST_EVERY - 1 else train)[clip.stem] = pose_vectors(joints[clip.stem])
    return build_motion_data(cmu_spec(parents), train, test)
