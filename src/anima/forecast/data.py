"""Motion forecasting datasets: sequences of 3D joints -> root-relative pose-vector windows.

A pose vector is the ``J - 1`` non-root joints minus the root joint (index 0), flattened to ``V = 3 (J - 1)``
values in meters. A window is ``t_his`` observed frames followed by ``t_pred`` future frames.

HumanEva-I protocol (PROTOCOLS.md): VideoPose3D ``data_3d_humaneva15.npz``; train ``Train/S1-3``, test
``Validate/S1-3``; excluded takes (wrong head position): train ``S3 Walking 1 chunk0/chunk2``, test
``S3 Walking 1 chunk4``; sequences shorter than one window dropped; 15 -> 60 frames at 60 Hz; test windows
start every ``t_his`` frames (190 windows). Training windows are drawn uniformly over all valid start frames
of all training sequences.

Validation (every dataset, :func:`carve_validation`): the last ``VAL_FRACTION`` of the frames (at least one
window) of every training sequence at least two windows long is cut off and becomes the validation split,
with windows every ``VAL_STRIDE`` frames. Train and validation frames never overlap, and the test split is
untouched, so every choice (hyperparameters, checkpoints, stopping) can be made without the test windows.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError

HUMANEVA_JOINTS = ("pelvis", "thorax", "lsho", "lelb", "lwri", "rsho", "relb", "rwri",
                   "lhip", "lkne", "lank", "rhip", "rkne", "rank", "head")  # fmt: skip
HUMANEVA_PARENTS = (-1, 0, 1, 2, 3, 1, 5, 6, 0, 8, 9, 0, 11, 12, 1)
HUMANEVA_FILE = ("pose3d", "humaneva_i", "data_3d_humaneva15.npz")
HUMANEVA_EXCLUDED = {
    ("Train/S3", "Walking 1 chunk0"),
    ("Train/S3", "Walking 1 chunk2"),
    ("Validate/S3", "Walking 1 chunk4"),
}
VAL_FRACTION = 0.25
VAL_STRIDE = 5


@dataclasses.dataclass(frozen=True)
class DatasetSpec:
    """What a model needs to know about a dataset: skeleton, frame rate and window lengths."""

    name: str
    fps: float
    t_his: int
    t_pred: int
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def pose_dim(self) -> int:
        """``V = 3 (J - 1)``: the root is removed from the pose vector."""
        return 3 * (self.num_joints - 1)

    @property
    def t_total(self) -> int:
        return self.t_his + self.t_pred


HUMANEVA = DatasetSpec("humaneva", 60.0, 15, 60, HUMANEVA_JOINTS, HUMANEVA_PARENTS)


def pose_vectors(positions: np.ndarray) -> np.ndarray:
    """Root-relative pose vectors, root removed.

    Args:
        positions: ``[T, J, 3]`` joint positions, meters, joint 0 the root.
    Returns:
        ``[T, 3 (J - 1)]`` float32: ``positions[:, 1:] - positions[:, :1]`` flattened per frame.
    """
    positions = np.asarray(positions)
    if positions.ndim != 3 or positions.shape[2] != 3:
        raise ValueError(f"positions must be [T, J, 3], got shape {positions.shape}")
    rel = positions[:, 1:] - positions[:, :1]
    return rel.reshape(positions.shape[0], -1).astype(np.float32)


def joints_from_pose_vectors(vectors: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pose_vectors` with the root at the origin: ``[..., V]`` -> ``[..., J, 3]``."""
    vectors = np.asarray(vectors)
    rel = vectors.reshape(*vectors.shape[:-1], -1, 3)
    root = np.zeros((*rel.shape[:-2], 1, 3), dtype=rel.dtype)
    return np.concatenate([root, rel], axis=-2)


def check_positions(path: str | Path, key: str, positions: np.ndarray, num_joints: int) -> np.ndarray:
    """Validate one ``[T, J, 3]`` array read from ``path``; raise MalformedFileError naming ``key`` if bad."""
    positions = np.asarray(positions)
    if positions.ndim != 3 or positions.shape[1:] != (num_joints, 3):
        raise MalformedFileError(
            path, f"{key}: expected joint positions [T, {num_joints}, 3], got shape {positions.shape}"
        )
    if not np.all(np.isfinite(positions)):
        bad = int(np.argwhere(~np.isfinite(positions))[0, 0])
        raise MalformedFileError(path, f"{key}: non-finite joint position (NaN/inf) at frame {bad}")
    return positions


@dataclasses.dataclass
class MotionData:
    """Train sequences and test windows of one dataset, as pose vectors (float32, meters).

    Attributes:
        spec: the dataset description.
        train: list of ``[T_i, V]`` training sequences (each ``T_i >= t_total``).
        test_windows: ``[N, t_total, V]`` evaluation windows.
        test_names: ``N`` labels ``"<sequence> @<start frame>"``.
        val_windows, val_names: the same for the validation split carved out of the training sequences.
    """

    spec: DatasetSpec
    train: list[np.ndarray]
    test_windows: np.ndarray
    test_names: list[str]
    val_windows: np.ndarray
    val_names: list[str]

    def __post_init__(self) -> None:
        t = self.spec.t_total
        self._starts = np.array(
            [(i, s) for i, seq in enumerate(self.train) for s in range(len(seq) - t + 1)], dtype=np.int64
        ).reshape(-1, 2)

    @property
    def num_train_windows(self) -> int:
        return len(self._starts)

    def sample_train(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """``[batch, t_total, V]`` training windows drawn uniformly over all valid starts."""
        if self.num_train_windows == 0:
            raise ValueError(f"{self.spec.name}: no training sequence is as long as one window")
        pick = self._starts[rng.integers(0, len(self._starts), size=batch)]
        t = self.spec.t_total
        return np.stack([self.train[i][s : s + t] for i, s in pick])


def windows(seq: np.ndarray, length: int, stride: int) -> np.ndarray:
    """``[n, length, V]`` windows of ``seq [T, V]`` starting at 0, stride, 2 stride, ... (full windows only)."""
    starts = range(0, len(seq) - length + 1, stride)
    return np.stack([seq[s : s + length] for s in starts]) if len(starts) else np.zeros((0, length, seq.shape[1]))


def carve_validation(
    spec: DatasetSpec, train: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, tuple[int, np.ndarray]]]:
    """Split every training sequence of at least two windows into a head (train) and a tail (validation).

    The tail is the last ``max(t_total, round(VAL_FRACTION * T))`` frames. Returns (train sequences,
    validation ``name -> (first frame, tail)``); shorter sequences stay whole in train.
    """
    t = spec.t_total
    head, tail = {}, {}
    for name, seq in train.items():
        if len(seq) < 2 * t:
            head[name] = seq
            continue
        cut = len(seq) - max(t, round(VAL_FRACTION * len(seq)))
        head[name], tail[name] = seq[:cut], (cut, seq[cut:])
    return head, tail


def _windows_of(
    spec: DatasetSpec, seqs: dict[str, tuple[int, np.ndarray]], stride: int
) -> tuple[np.ndarray, list[str]]:
    """Windows every ``stride`` frames of ``name -> (first frame, [T, V])`` and their labels."""
    t = spec.t_total
    wins, names = [], []
    for name, (first, seq) in seqs.items():
        if len(seq) < t:
            continue
        w = windows(seq, t, stride)
        wins.append(w)
        names += [f"{name} @{first + i * stride}" for i in range(len(w))]
    out = np.concatenate(wins).astype(np.float32) if wins else np.zeros((0, t, spec.pose_dim), np.float32)
    return out, names


def build_motion_data(spec: DatasetSpec, train: dict[str, np.ndarray], test: dict[str, np.ndarray]) -> MotionData:
    """Pose-vector sequences (``name -> [T, V]``) -> :class:`MotionData` with test and validation windows.

    Sequences shorter than ``spec.t_total`` are dropped; test windows start every ``spec.t_his`` frames;
    the validation split is carved out of ``train`` (:func:`carve_validation`).
    """
    head, tail = carve_validation(spec, train)
    train_seqs = [v for v in head.values() if len(v) >= spec.t_total]
    test_windows, test_names = _windows_of(spec, {k: (0, v) for k, v in test.items()}, spec.t_his)
    val_windows, val_names = _windows_of(spec, tail, VAL_STRIDE)
    return MotionData(spec, train_seqs, test_windows, test_names, val_windows, val_names)


def load_humaneva(path: str | Path | None = None) -> MotionData:
    """HumanEva-I under the DLow protocol (module docstring). ``path`` defaults to the shared data file."""
    if path is None:
        from anima.paths import require_data

        path = require_data(*HUMANEVA_FILE)
    path = Path(path)
    import pickle
    import zipfile

    try:
        raw = np.load(path, allow_pickle=True)["positions_3d"].item()
    except (OSError, KeyError, ValueError, AttributeError, pickle.UnpicklingError, zipfile.BadZipFile) as exc:
        raise MalformedFileError(path, f"not a VideoPose3D positions_3d npz: {exc}") from exc
    if not isinstance(raw, dict):
        raise MalformedFileError(path, "positions_3d must be a dict subject -> {take: [T, 15, 3]}")
    train: dict[str, np.ndarray] = {}
    test: dict[str, np.ndarray] = {}
    for subject in sorted(raw):
        part = "train" if subject.startswith("Train/") else "test" if subject.startswith("Validate/") else None
        if part is None:
            continue
        for take in raw[subject]:  # insertion order of the file
            if (subject, take) in HUMANEVA_EXCLUDED:
                continue
            key = f"{subject}/{take}"
            pos = check_positions(path, key, raw[subject][take], HUMANEVA.num_joints)
            (train if part == "train" else test)[key] = pose_vectors(pos)
    return build_motion_data(HUMANEVA, train, test)


def load_dataset(name: str) -> MotionData:
    """``humaneva`` or ``cmu`` from the shared data root."""
    if name == "humaneva":
        return load_humaneva()
    if name == "cmu":
        from anima.forecast.cmu import load_cmu

        return load_cmu()
    raise ValueError(f"unknown dataset {name!r}; valid: humaneva, cmu")


def split_windows(data: MotionData, split: str) -> np.ndarray:
    """The ``[N, t_total, V]`` windows of ``split`` ('val' or 'test')."""
    if split not in ("val", "test"):
        raise ValueError(f"unknown split {split!r}; valid: val, test")
    return data.val_windows if split == "val" else data.test_windows


def split_window(window: np.ndarray, t_his: int) -> tuple[np.ndarray, np.ndarray]:
    """``[..., t_total, V]`` -> (past ``[..., t_his, V]``, future ``[..., t_pred, V]``)."""
    return window[..., :t_his, :], window[..., t_his:, :]
