"""``anima ego render``: mocap clips -> head-camera sequences (frames, optical flow, ground-truth states).

Takes: the clips (sorted; with ``max_clips``, a subset drawn with ``seed``) are grouped by CMU subject (the
``SS`` of ``SS_TT.amc``) and, in a seeded order, chained ``chain`` at a time into long unsegmented takes
(:func:`anima.ego.world.chain_clips`), named ``SS_KK``. Each take gets its own scene, seeded from ``seed`` and
its name, and is rendered from the head camera at 30 fps (:mod:`anima.ego.world` documents the camera).

One ``NAME.npz`` per take (``np.savez_compressed``, written atomically), format ``anima.ego/1``:

=============== ====================== ===============================================================
key             shape, dtype           meaning
=============== ====================== ===============================================================
``frames``      [T, S, S, 3] uint8     head-camera RGB images, S = ``size`` pixels
``flow``        [T, S, S, 2] float16   DIS optical flow from frame t-1 to t, pixels (x right, y down);
                                       ``flow[0]`` is zero (:mod:`anima.ego.flow`)
``qpos``        [T, 39] float32        ground-truth cmu08 qpos: root position (m, world, Z up), root
                                       quaternion (wxyz), 32 hinge angles (rad, ``Motion.angles`` order)
``qvel``        [T, 38] float32        finite-difference qvel (MuJoCo convention: root linear velocity
                                       in world, angular velocity in the root frame; hinge rad/s)
``head_pos``    [T, 3] float32         head body position, m, world
``head_quat``   [T, 4] float32         head body orientation, wxyz, world
``camera_pos``  [T, 3] float32         head camera position, m, world
``camera_quat`` [T, 4] float32         head camera orientation, wxyz, world (looks along its -Z, +Y up)
``fps``         scalar                 30.0
``clips``       [K] str                the chained clips' file names, in order
``clip_starts`` [K] int                the take frame where each clip starts (the seams are blended)
``subject``     str                    CMU subject of every clip in the take
``size``,       scalars                image size (px) and vertical field of view (deg) of the camera
``fovy``
``seed``        scalar                 the seed of this dataset
``format``      str                    ``anima.ego/1``
=============== ====================== ===============================================================

With ``tail`` > 0 (the single-subject split), every take is cut at ``round((1 - tail) T)``: the first part
goes to ``OUT/train/NAME.npz`` and the rest to ``OUT/test/NAME.npz`` (the flow at the cut keeps its true
previous frame). With ``preview``, ``OUT/preview/NAME.mp4`` shows the frames beside their flow and
``OUT/headcam/NAME.mp4`` holds the frames alone at their own size (an input for ``anima ego run``).
``OUT/index.json`` lists the sequences, frame counts, settings and the render and flow speed (frames per CPU second).
The arrays are the same for the same clips, seed and settings (tests check it).
"""

from __future__ import annotations

import dataclasses
import json
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path, atomic_write_text
from anima.config import config_to_dict
from anima.ego.config import RenderConfig
from anima.ego.flow import flow_to_rgb, video_flow
from anima.ego.world import HEAD_CAMERA, HUMANOID, HeadCamRenderer, build_world, chain_clips, clip_qpos
from anima.errors import MalformedFileError

FORMAT = "anima.ego/1"
FPS = 30.0
ARRAY_KEYS = ("frames", "flow", "qpos", "qvel", "head_pos", "head_quat", "camera_pos", "camera_quat")
SCALAR_KEYS = ("fps", "clips", "clip_starts", "subject", "size", "fovy", "seed", "format")


@dataclasses.dataclass
class EgoSequence:
    """One take read back from its npz (arrays as stored; see the module docstring)."""

    name: str
    arrays: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def num_frames(self) -> int:
        return len(self.arrays["qpos"])

    @property
    def fps(self) -> float:
        return float(self.arrays["fps"])


def subject_of(path: Path) -> str:
    """The CMU subject of a clip file ``SS_TT.amc`` (its folder name when the stem has no underscore)."""
    stem = Path(path).stem
    return stem.split("_")[0] if "_" in stem else Path(path).parent.name


def plan_takes(paths: list[Path], cfg: RenderConfig, seed: int) -> list[tuple[str, list[Path]]]:
    """``(name, clips)`` of every take (see the module docstring)."""
    rng = np.random.default_rng(seed)
    paths = sorted(paths, key=lambda p: p.name)
    if cfg.max_clips is not None and cfg.max_clips < len(paths):
        keep = np.sort(rng.choice(len(paths), size=cfg.max_clips, replace=False))
        paths = [paths[i] for i in keep]
    by_subject: dict[str, list[Path]] = {}
    for path in paths:
        by_subject.setdefault(subject_of(path), []).append(path)
    takes = []
    for subject in sorted(by_subject):
        clips = [by_subject[subject][i] for i in rng.permutation(len(by_subject[subject]))]
        for k in range(0, len(clips), cfg.chain):
            takes.append((f"{subject}_{k // cfg.chain:02d}", clips[k : k + cfg.chain]))
    return takes


def render_take(name: str, clips: list[np.ndarray], clip_names: list[str], cfg: RenderConfig,
                seed: int) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """The arrays of one take (the npz keys) and its timings: render and flow CPU seconds of this process
    (``time.process_time``, so other jobs on a shared machine do not inflate them)."""
    from anima.humanoid.retarget import qpos_to_qvel

    qpos, starts = chain_clips(clips, cfg.blend)
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    model = build_world(qpos[:, :2], rng, cfg.size, boxes=cfg.boxes, walls=cfg.walls)
    renderer = HeadCamRenderer(model, cfg.size)
    frames, head, camera = [], [], []
    start = time.process_time()
    try:
        for q in qpos:
            renderer.pose(q)
            frames.append(renderer.frame())
            head.append(np.concatenate(renderer.head_pose()))
            camera.append(np.concatenate(renderer.camera_pose()))
    finally:
        renderer.close()
    render_s = time.process_time() - start
    start = time.process_time()
    flow = video_flow(np.stack(frames))
    flow_s = time.process_time() - start
    head_arr, camera_arr = np.array(head, np.float32), np.array(camera, np.float32)
    arrays = {
        "frames": np.stack(frames), "flow": flow.astype(np.float16), "qpos": qpos.astype(np.float32),
        "qvel": qpos_to_qvel(model, qpos, FPS).astype(np.float32),
        "head_pos": head_arr[:, :3], "head_quat": head_arr[:, 3:], "camera_pos": camera_arr[:, :3],
        "camera_quat": camera_arr[:, 3:], "fps": np.float32(FPS), "clips": np.array(clip_names),
        "clip_starts": np.array(starts), "subject": np.array(name.split("_")[0]), "size": np.int64(cfg.size),
        "fovy": np.float32(HEAD_CAMERA.fovy_deg), "seed": np.int64(seed), "format": np.array(FORMAT),
    }
    return arrays, {"render_s": render_s, "flow_s": flow_s}


def cut(arrays: dict[str, np.ndarray], frame: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """A take's arrays split at ``frame`` (the per-frame arrays; clip seams are re-based to each part)."""
    head, tail = dict(arrays), dict(arrays)
    for key in ARRAY_KEYS:
        head[key], tail[key] = arrays[key][:frame], arrays[key][frame:]
    starts = arrays["clip_starts"]
    head["clip_starts"], tail["clip_starts"] = starts[starts < frame], np.maximum(starts - frame, 0)
    return head, tail


def save_sequence(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def write_preview(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Head-camera frames beside their flow (color wheel), both at twice the size, 30 fps."""
    from anima.render import write_video

    def side_by_side():
        for frame, flow in zip(arrays["frames"], arrays["flow"], strict=True):
            pair = np.concatenate([frame, flow_to_rgb(flow.astype(np.float32))], axis=1)
            yield np.kron(pair, np.ones((2, 2, 1), np.uint8))

    write_video(path, side_by_side(), FPS)


def write_headcam(path: Path, frames: np.ndarray) -> None:
    """The head-camera frames alone at their own size, 30 fps: an input for ``anima ego run``."""
    from anima.render import write_video

    write_video(path, iter(frames), FPS)


def make_dataset(clips: list[str], out: str | Path, seed: int = 0, cfg: RenderConfig | None = None,
                 progress: Callable[[str], None] = print) -> list[Path]:
    """Render every take of ``clips`` (files, folders, list files) into ``out``; returns the npz paths."""
    from anima.track.library import clip_paths, load_library

    cfg = cfg or RenderConfig()
    out = Path(out)
    paths = clip_paths(clips)
    takes = plan_takes(paths, cfg, seed)
    library = load_library([str(p) for takes_clips in (c for _, c in takes) for p in takes_clips], HUMANOID, FPS,
                           warn=progress)
    by_path = dict(zip(library.paths, library.motions, strict=True))
    written, index = [], []
    for name, take_clips in takes:
        usable = [p for p in take_clips if p in by_path]
        if not usable:
            continue
        arrays, timing = render_take(name, [clip_qpos(by_path[p]) for p in usable], [p.stem for p in usable],
                                     cfg, seed)
        parts = _parts(arrays, cfg.tail)
        for part, part_arrays in parts.items():
            path = out / part / f"{name}.npz" if part else out / f"{name}.npz"
            save_sequence(path, part_arrays)
            written.append(path)
        if cfg.preview:
            write_preview(out / "preview" / f"{name}.mp4", arrays)
            write_headcam(out / "headcam" / f"{name}.mp4", arrays["frames"])
        frames = len(arrays["qpos"])
        index.append({"name": name, "clips": [p.stem for p in usable], "frames": frames,
                      "parts": {part or ".": len(a["qpos"]) for part, a in parts.items()},
                      "render_fps": frames / max(timing["render_s"], 1e-9),
                      "flow_fps": frames / max(timing["flow_s"], 1e-9)})
        progress(f"{name}: {frames} frames from {len(usable)} clip(s), render {index[-1]['render_fps']:.0f} "
                 f"frames per CPU second, flow {index[-1]['flow_fps']:.0f}")
    _write_index(out, index, cfg, seed, clips)
    return written


def _parts(arrays: dict[str, np.ndarray], tail: float) -> dict[str, dict[str, np.ndarray]]:
    if tail <= 0:
        return {"": arrays}
    head, rest = cut(arrays, round((1.0 - tail) * len(arrays["qpos"])))
    return {"train": head, "test": rest}


def _write_index(out: Path, index: list[dict], cfg: RenderConfig, seed: int, clips: list[str]) -> None:
    frames = sum(row["frames"] for row in index)
    render_fps = frames / sum(row["frames"] / row["render_fps"] for row in index) if index else 0.0
    flow_fps = frames / sum(row["frames"] / row["flow_fps"] for row in index) if index else 0.0
    summary = {"format": FORMAT, "sources": list(clips), "seed": seed, "config": config_to_dict(cfg),
               "camera": dataclasses.asdict(HEAD_CAMERA), "sequences": index, "frames": frames,
               "render_fps": render_fps, "flow_fps": flow_fps}
    atomic_write_text(out / "index.json", json.dumps(summary, indent=1))


def load_sequence(path: str | Path) -> EgoSequence:
    """Read one take, checking its format and keys (a bad file raises MalformedFileError naming it)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise MalformedFileError(path, f"not a readable npz: {exc}") from exc
    missing = [k for k in (*ARRAY_KEYS, *SCALAR_KEYS) if k not in arrays]
    if missing:
        raise MalformedFileError(path, f"not an anima ego sequence: missing {', '.join(missing)}")
    if str(arrays["format"]) != FORMAT:
        raise MalformedFileError(path, f"format {arrays['format']}, expected {FORMAT}")
    lengths = {k: len(arrays[k]) for k in ARRAY_KEYS}
    if len(set(lengths.values())) != 1:
        raise MalformedFileError(path, f"per-frame arrays differ in length: {lengths}")
    return EgoSequence(path.stem, arrays)


def load_folder(folder: str | Path) -> list[EgoSequence]:
    """Every sequence ``*.npz`` directly in ``folder``, sorted by name."""
    folder = Path(folder)
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"{folder}: no ego sequences (*.npz); make them with `anima ego render`")
    return [load_sequence(f) for f in files]
