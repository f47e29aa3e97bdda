"""A motion library: many clips retargeted onto one humanoid, resampled to the policy rate, cached.

Sources (:func:`clip_paths`): a clip file, a folder (every clip under it, recursively), a glob pattern, or
a list file (``.txt``/``.list`` that is not a DeepMimic clip): one path per line, relative to the list file,
``#`` comments and blank lines ignored. Clips: ASF/AMC (the skeleton found beside the clip, or
``skeleton``), BVH, DeepMimic, AMP ``.npy`` (:func:`anima.motion.load_motion`).

Each clip is read, retargeted onto the humanoid (:func:`anima.humanoid.retarget`; a skeleton it cannot map
raises, naming the missing joints) and resampled to ``fps``, then cached as arrays in ``cache_dir`` under
the SHA-256 of the clip's bytes, its skeleton file's bytes and the settings: the second load of a library
only hashes files and reads the arrays, and a changed file gets a new key. A clip that fails is skipped with
a one-line warning and counted in ``Library.skipped`` (``strict=True`` raises instead).
"""

from __future__ import annotations

import glob
import hashlib
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from anima.atomic import atomic_path
from anima.errors import MalformedFileError
from anima.humanoid import load_preset, retarget
from anima.motion import load_motion
from anima.motion.io import find_skeleton_for
from anima.motion.motion import Motion
from anima.motion.skeleton import Skeleton

CACHE_VERSION = "anima.track.library/1"  # bump when the cached arrays change meaning
CLIP_SUFFIXES = (".amc", ".bvh", ".npy", ".txt", ".json")
LIST_SUFFIXES = (".txt", ".list")
MIN_FRAMES = 2  # an episode needs one step


class LibraryError(ValueError):
    """A library that cannot be loaded (strict mode, or nothing usable)."""


def default_cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "anima" / "track"


@dataclass
class Library:
    motions: list[Motion]
    paths: list[Path]
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    cache_hits: int = 0

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.motions]

    @property
    def frames(self) -> int:
        return sum(m.num_frames for m in self.motions)


def _is_deepmimic(path: Path) -> bool:
    """DeepMimic clips are JSON; list files are plain paths."""
    with open(path, "rb") as f:
        return f.read(256).lstrip().startswith(b"{")


def _read_list(path: Path) -> list[Path]:
    out = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        entry = line.split("#", 1)[0].strip()
        if not entry:
            continue
        clip = (path.parent / entry).resolve()
        if not clip.exists():
            raise MalformedFileError(path, f"no such clip: {entry}", line=number)
        out.append(clip)
    return out


def _folder_clips(folder: Path) -> list[Path]:
    found = []
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix.lower() in CLIP_SUFFIXES:
            if path.suffix.lower() in (".txt", ".json") and not _is_deepmimic(path):
                continue  # README.txt, split lists: not clips
            found.append(path.resolve())
    return found


def clip_paths(sources: list[str] | tuple[str, ...]) -> list[Path]:
    """Every clip the sources name, in order, each once."""
    out: list[Path] = []
    for source in sources:
        path = Path(source).expanduser()
        if path.is_dir():
            out += _folder_clips(path)
        elif path.is_file() and path.suffix.lower() in LIST_SUFFIXES and not _is_deepmimic(path):
            out += _read_list(path)
        elif path.is_file():
            out.append(path.resolve())
        elif glob.has_magic(source):
            out += [Path(p).resolve() for p in sorted(glob.glob(os.path.expanduser(source), recursive=True))
                    if Path(p).is_file()]
        else:
            raise FileNotFoundError(f"{source}: no such clip, folder, list file or matching glob")
    return list(dict.fromkeys(out))


def _skeleton_file(path: Path, skeleton: str | None) -> Path | None:
    if skeleton:
        return Path(skeleton)
    return find_skeleton_for(path) if path.suffix.lower() == ".amc" else None


def cache_key(path: Path, skeleton_file: Path | None, humanoid: str, fps: float) -> str:
    digest = hashlib.sha256(f"{CACHE_VERSION}|{humanoid}|{fps:.6f}|{path.suffix.lower()}".encode())
    digest.update(path.read_bytes())
    if skeleton_file is not None and skeleton_file.is_file():
        digest.update(b"|skeleton|")
        digest.update(skeleton_file.read_bytes())
    return digest.hexdigest()


def _convert(path: Path, skeleton_file: Path | None, target: Skeleton, fps: float) -> Motion:
    source = load_motion(path, skeleton=skeleton_file)
    motion = retarget(source, target).resample(fps)
    if motion.num_frames < MIN_FRAMES:
        raise MalformedFileError(path, f"{motion.num_frames} frame(s) at {fps:g} Hz: too short to track")
    return motion


def _save(cache_file: Path, motion: Motion) -> None:
    with atomic_path(cache_file) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, root_pos=motion.root_pos, root_quat=motion.root_quat, angles=motion.angles,
                     fps=motion.fps, cyclic=motion.cyclic, name=motion.name)


def _load(cache_file: Path, target: Skeleton) -> Motion:
    with np.load(cache_file) as z:
        return Motion(target, float(z["fps"]), z["root_pos"], z["root_quat"], z["angles"],
                      name=str(z["name"]), cyclic=bool(z["cyclic"]))


def load_library(sources: list[str] | tuple[str, ...], humanoid: str = "cmu08", fps: float = 30.0,
                 cache_dir: str | Path | None = None, strict: bool = False, skeleton: str | None = None,
                 warn=None) -> Library:
    """Load every clip of ``sources`` onto ``humanoid`` at ``fps`` (see the module docstring)."""
    warn = warn or (lambda text: print(text, file=sys.stderr))
    cache = Path(cache_dir) if cache_dir else default_cache_dir()
    library = Library([], [])
    target = load_preset(humanoid)
    for path in clip_paths(sources):
        try:
            skeleton_file = _skeleton_file(path, skeleton)
            cache_file = cache / f"{cache_key(path, skeleton_file, humanoid, fps)}.npz"
            if cache_file.is_file():
                motion = _load(cache_file, target)
                library.cache_hits += 1
            else:
                motion = _convert(path, skeleton_file, target, fps)
                _save(cache_file, motion)
        except (OSError, ValueError, KeyError) as exc:  # parse, retarget and too-short errors
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            where = reason if reason.startswith(str(path)) else f"{path}: {reason}"
            if strict:
                raise LibraryError(where) from exc
            warn(f"warning: skipped {where}")
            library.skipped.append((path, reason))
            continue
        library.motions.append(motion)
        library.paths.append(path)
    if not library.motions:
        raise LibraryError(f"no usable clip in {list(sources)} ({len(library.skipped)} skipped)")
    return library
