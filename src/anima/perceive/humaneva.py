"""HumanEva-I for pose estimation: the 15-joint 3D positions with their ground-truth 2D keypoints.

Files (VideoPose3D preprocessing, ``../shared/data/pose3d/humaneva_i``, see its PROVENANCE.md):
``data_3d_humaneva15.npz`` (``positions_3d``: ``{"Train/S1": {"Walking 1 chunk0": [T, 15, 3]}}``) and
``data_2d_humaneva15_gt.npz`` (``positions_2d``: the same keys, a list of 3 cameras C1-C3 of ``[T, 15, 2]``
pixels). 60 Hz, images 640 x 480.

Units and axes: the 3D positions are already meters in HumanEva's Vicon world frame, which is Z up with
the floor at ``z ~ 0`` (VideoPose3D divided HumanEva's millimeters by 1000 and kept the axes): ankles sit
6-10 cm above ``z = 0`` and the head 1.5-1.7 m; so they are anima's world frame as they are (no conversion).

Splits: train on ``Train/S1-S3``, test on ``Validate/S1-S3`` (VideoPose3D, DLow). The takes with a wrong
head position (``anima.forecast.data.HUMANEVA_EXCLUDED``: train S3 Walking 1 chunk0/chunk2, test S3
Walking 1 chunk4) are left out of both. **Validation carve** (:func:`carve_validation`): the last
``VAL_FRACTION`` of the frames of every training take of at least ``MIN_CARVE_FRAMES`` frames becomes a
validation take ``"<take> val"``; shorter takes stay whole in train. Train and validation frames never
overlap and the test split is never read for a choice.
"""

from __future__ import annotations

import dataclasses
import pickle
import zipfile
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.forecast.data import HUMANEVA_EXCLUDED, HUMANEVA_JOINTS, HUMANEVA_PARENTS, check_positions

FOLDER = ("pose3d", "humaneva_i")
FILE_3D = "data_3d_humaneva15.npz"
FILE_2D = "data_2d_humaneva15_gt.npz"
FPS = 60.0
IMAGE_SIZE = (640, 480)
NUM_JOINTS = 15
NUM_CAMERAS = 3
SUBJECTS = ("S1", "S2", "S3")
ACTIONS = ("Walking", "Jog", "Box", "Gestures", "ThrowCatch")
TABLE_ACTIONS = {"Walk": "Walking", "Jog": "Jog", "Box": "Box"}
"""The per-action table of the protocol: its column name -> HumanEva's action name."""
PELVIS, THORAX, HEAD = 0, 1, 14
ANKLES = (10, 13)
JOINTS = HUMANEVA_JOINTS
PARENTS = HUMANEVA_PARENTS
VAL_FRACTION = 0.2
MIN_CARVE_FRAMES = 100


@dataclasses.dataclass(frozen=True)
class Take:
    """One HumanEva take: world joints ``[T, 15, 3]`` (m) and the GT keypoints ``[3, T, 15, 2]`` (px) of C1-C3."""

    partition: str  # "Train" or "Validate"
    subject: str  # "S1"
    name: str  # "Walking 1 chunk0"; a validation carve adds " val"
    joints: np.ndarray
    keypoints: np.ndarray
    first_frame: int = 0  # index of frame 0 in the original take (carved tails start later)

    @property
    def action(self) -> str:
        return self.name.split(" ")[0]

    @property
    def key(self) -> str:
        return f"{self.partition}/{self.subject}/{self.name}"

    @property
    def num_frames(self) -> int:
        return len(self.joints)


@dataclasses.dataclass(frozen=True)
class HumanEva:
    """The three splits: ``train`` (heads of the Train takes), ``val`` (their tails), ``test`` (Validate)."""

    train: list[Take]
    val: list[Take]
    test: list[Take]

    def split(self, name: str) -> list[Take]:
        if name not in ("train", "val", "test"):
            raise ValueError(f"unknown split {name!r}; valid: train, val, test")
        return getattr(self, name)

    def all_train_takes(self) -> list[Take]:
        """Train and validation takes together (the whole ``Train`` partition, e.g. for camera fitting)."""
        return self.train + self.val


def _read_dict(path: Path, key: str) -> dict:
    try:
        with np.load(path, allow_pickle=True) as f:
            raw = f[key].item()
    except (OSError, KeyError, ValueError, AttributeError, pickle.UnpicklingError, zipfile.BadZipFile) as exc:
        raise MalformedFileError(path, f"not a VideoPose3D npz with a {key!r} dict: {exc}") from exc
    if not isinstance(raw, dict) or not all(isinstance(v, dict) for v in raw.values()):
        raise MalformedFileError(path, f"{key} must be a dict 'Partition/Subject' -> {{take: array}}")
    return raw


def _check_keypoints(path: Path, key: str, cams: object, num_frames: int) -> np.ndarray:
    if not isinstance(cams, list | tuple) or len(cams) != NUM_CAMERAS:
        raise MalformedFileError(path, f"{key}: expected a list of {NUM_CAMERAS} camera arrays")
    arrays = [np.asarray(c) for c in cams]
    for i, a in enumerate(arrays):
        if a.shape != (num_frames, NUM_JOINTS, 2):
            raise MalformedFileError(path, f"{key}: camera C{i + 1} keypoints have shape {a.shape}, expected "
                                           f"({num_frames}, {NUM_JOINTS}, 2) like the 3D take")
        if not np.all(np.isfinite(a)):
            raise MalformedFileError(path, f"{key}: camera C{i + 1} has non-finite keypoints")
    return np.stack(arrays).astype(np.float64)


def read_takes(folder: str | Path) -> list[Take]:
    """Every take of ``Train/S1-3`` and ``Validate/S1-3`` in ``folder`` (both npz files), exclusions dropped."""
    folder = Path(folder)
    path3, path2 = folder / FILE_3D, folder / FILE_2D
    for p in (path3, path2):
        if not p.is_file():
            raise FileNotFoundError(f"{p} does not exist (HumanEva-I, see `anima data list`)")
    raw3, raw2 = _read_dict(path3, "positions_3d"), _read_dict(path2, "positions_2d")
    takes = []
    for partition in ("Train", "Validate"):
        for subject in SUBJECTS:
            group = f"{partition}/{subject}"
            if group not in raw3:
                raise MalformedFileError(path3, f"no {group!r} entry (has {sorted(raw3)})")
            for name, positions in raw3[group].items():
                if (group, name) in HUMANEVA_EXCLUDED:
                    continue
                key = f"{group}/{name}"
                joints = check_positions(path3, key, positions, NUM_JOINTS).astype(np.float64)
                if name not in raw2.get(group, {}):
                    raise MalformedFileError(path2, f"{key}: no 2D keypoints for this 3D take")
                kp = _check_keypoints(path2, key, raw2[group][name], len(joints))
                takes.append(Take(partition, subject, name, joints, kp))
    return takes


def carve_validation(takes: list[Take]) -> tuple[list[Take], list[Take]]:
    """(train heads, validation tails) of training takes (module docstring)."""
    head, tail = [], []
    for take in takes:
        if take.num_frames < MIN_CARVE_FRAMES:
            head.append(take)
            continue
        cut = take.num_frames - round(VAL_FRACTION * take.num_frames)
        head.append(dataclasses.replace(take, joints=take.joints[:cut], keypoints=take.keypoints[:, :cut]))
        tail.append(dataclasses.replace(take, name=f"{take.name} val", joints=take.joints[cut:],
                                        keypoints=take.keypoints[:, cut:], first_frame=cut))
    return head, tail


def load_humaneva(folder: str | Path | None = None) -> HumanEva:
    """HumanEva-I from ``folder`` (default: the shared data root), split as in the module docstring."""
    if folder is None:
        from anima.paths import require_data

        folder = require_data(*FOLDER)
    takes = read_takes(folder)
    train, val = carve_validation([t for t in takes if t.partition == "Train"])
    return HumanEva(train, val, [t for t in takes if t.partition == "Validate"])
