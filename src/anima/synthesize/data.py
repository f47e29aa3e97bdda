"""Windows of p = 30 past and f = 60 future feature frames from CMU clips, under two protocols.

Clips: ``mocap/cmu_amc_large`` (its ``splits/train.txt`` and ``splits/test.txt``), retargeted onto cmu08 at
30 Hz by :func:`anima.track.library.load_library`, then turned into features (:mod:`.features`, which drops
each clip's frame 0). A clip yields windows only if it has at least ``p + f + 1 = 91`` frames (3 s); the
shorter ones (most of the runs, CMU's capture area being ~8 m long) are listed but unused.

Protocols (the Human3.6M ones of the thesis, by clip since CMU has takes, not sessions):

- ``cross``: test = the test-list clips of the subjects that have no training clip (07, 10, 35);
  validation = every clip of training subjects 02 and 49 (the two with the widest activity mix: walk, run,
  jump, punch; walk, jump, cartwheel, dance, balance), so it measures unseen bodies too;
  train = the other training-list clips.
- ``mix``: test = the test-list clips of the subjects that also have training clips (different takes of
  seen subjects); validation = every ``MIX_VAL_EVERY``-th usable training clip in list order (different
  takes again); train = the other training-list clips.

Training windows are drawn uniformly over every start frame of every train clip; validation and test
windows start every ``EVAL_STRIDE`` frames. Features are standardized with the mean and standard deviation
of the train clips' frames (each std floored at ``MIN_STD``: the cmu08 clavicle hinges never move).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from anima.synthesize.features import clip_features, feature_names, start_of

PROTOCOLS = ("mix", "cross")
DATASET = ("mocap", "cmu_amc_large")
HUMANOID = "cmu08"
FPS = 30.0
PAST, FUTURE = 30, 60
EVAL_STRIDE = 15
MIX_VAL_EVERY = 5
CROSS_VAL_SUBJECTS = ("02", "49")
MIN_STD = 0.01


def subject_of(clip: str) -> str:
    """CMU subject of a clip name ``SS_TT`` (``"105_31" -> "105"``)."""
    match = re.fullmatch(r"(\d+)_\d+", clip)
    if match is None:
        raise ValueError(f"{clip!r} is not a CMU clip name SS_TT")
    return match.group(1)


def window_count(frames: int, stride: int) -> int:
    """Windows of ``PAST + FUTURE`` feature frames (clip frames minus 1) starting every ``stride`` frames."""
    usable = frames - 1 - (PAST + FUTURE)
    return 0 if usable < 0 else usable // stride + 1


def assign_clips(
    protocol: str, train_list: list[str], test_list: list[str], frames: dict[str, int]
) -> dict[str, list[str]]:
    """``{"train", "val", "test"}`` -> clip names under ``protocol`` (module docstring), in list order.

    Args:
        train_list, test_list: the clip names of ``splits/train.txt`` and ``splits/test.txt``.
        frames: clip name -> frame count at 30 Hz (decides which training clips are usable for ``mix``).
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
    seen = {subject_of(c) for c in train_list}
    if protocol == "cross":
        test = [c for c in test_list if subject_of(c) not in seen]
        val = [c for c in train_list if subject_of(c) in CROSS_VAL_SUBJECTS]
    else:
        test = [c for c in test_list if subject_of(c) in seen]
        usable = [c for c in train_list if window_count(frames[c], EVAL_STRIDE) > 0]
        val = usable[MIX_VAL_EVERY - 1 :: MIX_VAL_EVERY]
    held = set(val)
    return {"train": [c for c in train_list if c not in held], "val": val, "test": test}


@dataclasses.dataclass(frozen=True)
class Clip:
    """One clip as features ``[T, V]`` (float32) with its integration start (root position, heading)."""

    name: str
    features: np.ndarray
    start_pos: np.ndarray
    start_heading: float


@dataclasses.dataclass
class Normalizer:
    """Per-feature standardization ``(x - mean) / std``."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, clips: list[Clip]) -> Normalizer:
        frames = np.concatenate([c.features for c in clips]).astype(np.float64)
        return cls(frames.mean(axis=0).astype(np.float32), np.maximum(frames.std(axis=0), MIN_STD).astype(np.float32))

    def encode(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean) / self.std).astype(np.float32)

    def decode(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) * self.std + self.mean).astype(np.float32)

    def to_dict(self) -> dict[str, list[float]]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, list[float]]) -> Normalizer:
        return cls(np.asarray(d["mean"], np.float32), np.asarray(d["std"], np.float32))


def eval_windows(clips: list[Clip]) -> tuple[np.ndarray, list[str]]:
    """``[N, PAST + FUTURE, V]`` windows every ``EVAL_STRIDE`` frames and labels ``"clip @start"``."""
    t = PAST + FUTURE
    wins, names = [], []
    for clip in clips:
        for start in range(0, len(clip.features) - t + 1, EVAL_STRIDE):
            wins.append(clip.features[start : start + t])
            names.append(f"{clip.name} @{start}")
    dim = clips[0].features.shape[1] if clips else 0
    return (np.stack(wins) if wins else np.zeros((0, t, dim), np.float32)), names


@dataclasses.dataclass
class SynthData:
    """The clips of one protocol as features, the train normalizer, and the evaluation windows (raw units)."""

    protocol: str
    names: tuple[str, ...]
    clips: dict[str, list[Clip]]
    normalizer: Normalizer

    def __post_init__(self) -> None:
        t = PAST + FUTURE
        self.train_seqs = [self.normalizer.encode(c.features) for c in self.clips["train"] if len(c.features) >= t]
        self._starts = np.array(
            [(i, s) for i, seq in enumerate(self.train_seqs) for s in range(len(seq) - t + 1)], dtype=np.int64
        ).reshape(-1, 2)
        self.val_windows, self.val_names = eval_windows(self.clips["val"])
        self.test_windows, self.test_names = eval_windows(self.clips["test"])

    @property
    def dim(self) -> int:
        return len(self.names)

    def sample_train(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """``[batch, PAST + FUTURE, V]`` normalized training windows drawn uniformly over all start frames."""
        if len(self._starts) == 0:
            raise ValueError(f"{self.protocol}: no training clip is as long as one window")
        pick = self._starts[rng.integers(0, len(self._starts), size=batch)]
        t = PAST + FUTURE
        return np.stack([self.train_seqs[i][s : s + t] for i, s in pick])


def _clip_names(list_file: Path) -> list[str]:
    from anima.track.library import clip_paths

    return [p.stem for p in clip_paths([str(list_file)])]


def load_protocol(protocol: str, root: str | Path | None = None, cache_dir: str | Path | None = None) -> SynthData:
    """The clips of ``protocol`` from ``cmu_amc_large`` (``root`` defaults to the shared data folder)."""
    from anima.track.library import load_library

    if root is None:
        from anima.paths import require_data

        root = require_data(*DATASET)
    splits = Path(root) / "splits"
    lists = {part: _clip_names(splits / f"{part}.txt") for part in ("train", "test")}
    library = load_library([str(splits / "train.txt"), str(splits / "test.txt")], humanoid=HUMANOID, fps=FPS,
                           cache_dir=cache_dir, strict=True)
    motions = {path.stem: m for path, m in zip(library.paths, library.motions, strict=True)}
    frames = {name: m.num_frames for name, m in motions.items()}
    roles = assign_clips(protocol, lists["train"], lists["test"], frames)
    clips = {role: [Clip(n, clip_features(motions[n]), *start_of(motions[n])) for n in names]
             for role, names in roles.items()}
    names = feature_names(library.motions[0].skeleton.dof_names)
    return SynthData(protocol, names, clips, Normalizer.fit(clips["train"]))
