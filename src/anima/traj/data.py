"""ETH/UCY trajectory files and the standard leave-one-scene-out windows.

File format (``../shared/data/eth_ucy/PROVENANCE.md``): whitespace-separated rows ``frame id x y``, no
header; x, y in meters on the ground plane. The frame step is inferred from the data (10 for ETH/UCY,
i.e. 0.4 s at 2.5 Hz) so other files in the same layout with another step also work.

Protocol (``../shared/spec/PROTOCOLS.md``): for every start frame s, every agent present at all
``OBS_LEN + PRED_LEN`` frames s, s+step, ..., s+19*step is one scored item. A :class:`Window` gathers all
such agents of one (file, start frame): its ``obs`` holds frames 0..7 and ``fut`` frames 8..19. Only
``obs`` is ever given to a model at test time (see :func:`model_inputs` and ``tests/traj/test_no_leak.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError

OBS_LEN = 8
"""Observed frames per window (3.2 s at 2.5 Hz), the last one is the current frame t = 0."""
PRED_LEN = 12
"""Predicted frames per window (4.8 s at 2.5 Hz)."""
SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
"""The five leave-one-out scenes, each a folder ``<scene>/{train,val,test}`` in the data root."""


@dataclass(frozen=True)
class Track:
    """One file as a dense grid: ``pos[f, a]`` is agent a at grid frame f (meters), NaN where absent.

    Grid frame f is the raw frame ``first_frame + f * step``; ``ids[a]`` is the file's agent id.
    """

    path: Path
    first_frame: float
    step: float
    ids: np.ndarray  # [A] float agent ids as written in the file
    pos: np.ndarray  # [F, A, 2] float32 meters, NaN where the agent is absent


@dataclass(frozen=True)
class Window:
    """All agents fully present in one 20-frame window of one file.

    ``obs`` is [N, OBS_LEN, 2] and ``fut`` [N, PRED_LEN, 2], float32 meters in the file's world frame.
    """

    source: str
    start_frame: float
    agent_ids: np.ndarray  # [N]
    obs: np.ndarray
    fut: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.obs.shape[0])


def _parse_rows(path: Path) -> np.ndarray:
    rows = []
    with open(path) as f:
        for lineno, line in enumerate(f, start=1):
            text = line.strip()
            if not text:
                continue
            parts = text.split()
            if len(parts) != 4:
                raise MalformedFileError(path, f"expected 4 columns (frame id x y), got {len(parts)}", lineno)
            try:
                values = [float(p) for p in parts]
            except ValueError:
                raise MalformedFileError(path, f"non-numeric value in {text!r}", lineno) from None
            if not all(math.isfinite(v) for v in values):
                raise MalformedFileError(path, f"NaN or infinite value in {text!r}", lineno)
            rows.append((*values, lineno))
    if not rows:
        raise MalformedFileError(path, "file holds no rows")
    return np.asarray(rows, dtype=np.float64)


def infer_frame_step(frames: np.ndarray) -> float:
    """The frame step: the most common gap between consecutive distinct frame numbers (the smallest on ties).

    ``frames`` is any array of raw frame numbers. Returns 1.0 for a file with a single frame. The mode, not
    the smallest gap, so one stray frame is reported as off the grid instead of silently shrinking the step.
    """
    unique = np.unique(frames)
    if unique.size < 2:
        return 1.0
    gaps, counts = np.unique(np.round(np.diff(unique), 9), return_counts=True)
    return float(gaps[np.argmax(counts)])


def read_track(path: str | Path) -> Track:
    """Read one ``frame id x y`` file into a :class:`Track`.

    Raises :class:`MalformedFileError` naming the file and line for a wrong column count, a non-number,
    NaN/inf, a duplicated (frame, id) row, or a frame that is off the inferred step grid.
    """
    path = Path(path)
    rows = _parse_rows(path)
    frames, ids, xy, lines = rows[:, 0], rows[:, 1], rows[:, 2:4], rows[:, 4].astype(int)
    step = infer_frame_step(frames)
    first = float(frames.min())
    grid = (frames - first) / step
    grid_idx = np.rint(grid).astype(np.int64)
    off = np.abs(grid - grid_idx) > 1e-6
    if off.any():
        i = int(np.argmax(off))
        raise MalformedFileError(path, f"frame {frames[i]:g} is not on the step-{step:g} grid", int(lines[i]))
    uids, agent_idx = np.unique(ids, return_inverse=True)
    key = grid_idx * len(uids) + agent_idx
    order = np.argsort(key, kind="stable")
    dup = np.flatnonzero(np.diff(key[order]) == 0)
    if dup.size:
        i, j = order[dup[0]], order[dup[0] + 1]
        first_line, second_line = sorted((int(lines[i]), int(lines[j])))
        raise MalformedFileError(
            path,
            f"duplicated (frame {frames[j]:g}, id {ids[j]:g}) row, first seen on line {first_line}",
            second_line,
        )
    pos = np.full((int(grid_idx.max()) + 1, len(uids), 2), np.nan, dtype=np.float32)
    pos[grid_idx, agent_idx] = xy
    return Track(path=path, first_frame=first, step=step, ids=uids, pos=pos)


def track_windows(track: Track, obs_len: int = OBS_LEN, pred_len: int = PRED_LEN) -> list[Window]:
    """Every window of ``obs_len + pred_len`` consecutive grid frames that has at least one full agent.

    Start frames run over every grid frame; an agent belongs to a window when it is present at all its
    frames. Windows come in start-frame order, agents in id order.
    """
    length = obs_len + pred_len
    present = ~np.isnan(track.pos[..., 0])  # [F, A]
    num_frames = present.shape[0]
    if num_frames < length:
        return []
    # full[s, a]: agent a present in all frames s..s+length-1 (a sliding-window AND via cumulative sums)
    csum = np.concatenate([np.zeros((1, present.shape[1]), np.int64), np.cumsum(present, axis=0)])
    full = (csum[length:] - csum[:-length]) == length  # [F - length + 1, A]
    out = []
    for s in np.flatnonzero(full.any(axis=1)):
        agents = np.flatnonzero(full[s])
        seg = track.pos[s : s + length, agents].transpose(1, 0, 2)  # [N, length, 2]
        out.append(
            Window(
                source=track.path.name,
                start_frame=track.first_frame + s * track.step,
                agent_ids=track.ids[agents],
                obs=np.ascontiguousarray(seg[:, :obs_len]),
                fut=np.ascontiguousarray(seg[:, obs_len:]),
            )
        )
    return out


def load_folder(folder: str | Path) -> list[Window]:
    """Windows of every ``*.txt`` file in ``folder`` (sorted by name)."""
    folder = Path(folder)
    files = sorted(folder.glob("*.txt"))
    if not files:
        raise FileNotFoundError(f"{folder}: no *.txt trajectory files")
    windows: list[Window] = []
    for f in files:
        windows.extend(track_windows(read_track(f)))
    return windows


def split_folder(scene: str, split: str, root: str | Path | None = None) -> Path:
    """``<root>/<scene>/<split>``; ``root`` defaults to ``<data root>/eth_ucy``."""
    if root is None:
        from anima.paths import require_data

        return require_data("eth_ucy", scene, split)
    return Path(root) / scene / split


def load_split(scene: str, split: str, root: str | Path | None = None) -> list[Window]:
    """Windows of one split ('train', 'val' or 'test') of a leave-one-out scene."""
    return load_folder(split_folder(scene, split, root))


def count_items(windows: list[Window]) -> int:
    """Number of scored (agent, start frame) items."""
    return sum(w.num_agents for w in windows)


def rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate [..., 2] points about the origin by ``angle`` radians (counter-clockwise)."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]], dtype=points.dtype)
    return points @ rot.T


def model_inputs(window: Window) -> np.ndarray:
    """What a forecaster may see of a window: the observed positions only, [N, OBS_LEN, 2] meters."""
    return window.obs
