"""BVH (Biovision Hierarchy) reader and writer, any channel order.

Each joint's rotation channels are applied in the listed order, first outermost (R = R_c0 R_c1 R_c2),
which is also anima's hinge order, so channel angles become hinge angles unchanged.

Translation channels: on the root they move the root (added to its OFFSET). Files from other studios put
6 channels (translation + rotation) on every joint; there a joint's translation channels hold its position
in the parent frame (the exporters' convention: they repeat the OFFSET), except that all-zero channels
leave the OFFSET in place. Anima's skeleton has fixed bones, so a translation that stays constant over the
clip becomes the joint's offset (exact), and one that moves is folded in as its mean over the clip; the
largest distance from that mean is reported in ``Motion.source.notes`` (``anima info`` prints it).

Units: ``unit=None`` infers m, cm, mm, inches or the CMU unit (0.056444 m) from the standing height (see
:mod:`anima.motion.units`); ``up=None`` infers Y or Z up from the first frame. The root is rotated so that
anima's world is Z up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.atomic import atomic_path
from anima.errors import MalformedFileError
from anima.motion.motion import Motion, SourceInfo
from anima.motion.rotations import euler_to_quat, quat_conj, quat_mul, quat_rotate, quat_to_euler
from anima.motion.skeleton import Joint, Skeleton, bone_end_from_children
from anima.motion.units import infer_unit, standing_height, unit_scale

_ROT = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_POS = {"xposition": 0, "yposition": 1, "zposition": 2}
Y_UP_TO_Z_UP = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
CONSTANT_TOLERANCE = 1e-5  # file units: BVH values are printed with ~6 decimals


class _Tokens:
    """Whitespace tokens with their line numbers."""

    def __init__(self, path: Path, lines: list[str]):
        self.path = path
        self.items = [(i + 1, tok) for i, line in enumerate(lines) for tok in line.split()]
        self.pos = 0

    def next(self, what: str) -> tuple[int, str]:
        if self.pos >= len(self.items):
            last = self.items[-1][0] if self.items else None
            raise MalformedFileError(self.path, f"file ends early, expected {what}", last)
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        line, tok = self.next(word)
        if tok.upper() != word.upper():
            raise MalformedFileError(self.path, f"expected {word!r}, got {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        line, tok = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise MalformedFileError(self.path, f"expected a number for {what}, got {tok!r}", line) from None
        if not np.isfinite(v):
            raise MalformedFileError(self.path, f"non-finite {what}", line)
        return v


def _parse_channels(tok: _Tokens, name: str) -> tuple[int, list[str]]:
    line = tok.expect("CHANNELS")
    count = tok.number("channel count")
    if count != int(count) or not 0 <= count <= 6:
        raise MalformedFileError(tok.path, f"joint {name}: channel count must be 0-6, got {count:g}", line)
    channels = [tok.next("channel")[1].lower() for _ in range(int(count))]
    for c in channels:
        if c not in _ROT and c not in _POS:
            raise MalformedFileError(tok.path, f"unknown channel {c!r} in joint {name}", line)
    if len(set(channels)) != len(channels):
        raise MalformedFileError(tok.path, f"joint {name} repeats a channel: {channels}", line)
    return line, channels


def _parse_hierarchy(tok: _Tokens) -> list[dict]:
    """Returns joints as dicts: name, parent, offset, channels, end (end-site offset or None), line."""
    joints: list[dict] = []
    tok.expect("HIERARCHY")
    line, kind = tok.next("ROOT")
    if kind.upper() != "ROOT":
        raise MalformedFileError(tok.path, f"expected ROOT, got {kind!r}", line)
    seen: set[str] = set()

    def parse_joint(parent: int) -> None:
        name_line, name = tok.next("joint name")
        if name in seen:
            raise MalformedFileError(tok.path, f"joint name {name!r} used twice", name_line)
        seen.add(name)
        tok.expect("{")
        tok.expect("OFFSET")
        offset = np.array([tok.number("OFFSET x"), tok.number("OFFSET y"), tok.number("OFFSET z")])
        line, channels = _parse_channels(tok, name)
        joints.append({"name": name, "parent": parent, "offset": offset, "channels": channels, "end": None,
                       "line": line})
        me = len(joints) - 1
        while True:
            line, word = tok.next("JOINT, End Site or }")
            w = word.upper()
            if w == "JOINT":
                parse_joint(me)
            elif w == "END":
                tok.expect("Site")
                tok.expect("{")
                tok.expect("OFFSET")
                end = np.array([tok.number("End Site x"), tok.number("End Site y"), tok.number("End Site z")])
                tok.expect("}")
                joints[me]["end"] = end
            elif w == "}":
                return
            else:
                raise MalformedFileError(tok.path, f"unexpected {word!r} in joint {name}", line)

    parse_joint(-1)
    return joints


def _motion_header(path: Path, lines: list[str], motion_line: int) -> tuple[int, float]:
    """Frame count and frame time from the two lines after MOTION (1-based line numbers in errors)."""
    where = motion_line + 2
    header = [lines[motion_line + k].split(":") for k in (1, 2) if motion_line + k < len(lines)]
    if len(header) < 2 or header[0][0].strip().lower() != "frames" or "frame time" not in \
            header[1][0].strip().lower():
        raise MalformedFileError(path, "expected 'Frames:' and 'Frame Time:' after MOTION", where)
    try:
        n_frames = int(header[0][1])
    except (ValueError, IndexError):
        raise MalformedFileError(path, "Frames must be a whole number", where) from None
    try:
        frame_time = float(header[1][1])
    except (ValueError, IndexError):
        raise MalformedFileError(path, "Frame Time must be a number", where + 1) from None
    if n_frames < 1:
        raise MalformedFileError(path, f"Frames must be at least 1, got {n_frames}", where)
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise MalformedFileError(path, f"Frame Time must be positive, got {frame_time}", where + 1)
    return n_frames, frame_time


def _frame_data(path: Path, lines: list[str], first: int, n_frames: int, n_channels: int) -> np.ndarray:
    """The [T, C] channel values; ``first`` is the 0-based index of the first frame line."""
    data_lines = lines[first:first + n_frames]
    if len(data_lines) < n_frames:
        raise MalformedFileError(path, f"header says {n_frames} frames, file has {len(data_lines)}",
                                 first + len(data_lines))
    extra = next((k for k in range(first + n_frames, len(lines)) if lines[k].strip()), None)
    if extra is not None:
        raise MalformedFileError(path, f"more frame lines than the header's {n_frames}", extra + 1)
    data = np.empty((n_frames, n_channels))
    for k, line in enumerate(data_lines):
        vals = line.split()
        if len(vals) != n_channels:
            raise MalformedFileError(path, f"frame has {len(vals)} values, expected {n_channels}", first + k + 1)
        try:
            data[k] = np.array(vals, dtype=np.float64)
        except ValueError:
            raise MalformedFileError(path, "frame holds a non-number", first + k + 1) from None
        if not np.all(np.isfinite(data[k])):
            raise MalformedFileError(path, "frame holds NaN/inf", first + k + 1)
    return data


def read_bvh(path: str | Path, unit: str | None = None, up: str | None = None) -> Motion:
    """Read a BVH file into a :class:`Motion` (Z up, meters). ``unit``: the file's length unit
    (m, cm, mm, inch, cmu), inferred from the standing height when None."""
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    motion_line = next((i for i, ln in enumerate(lines) if ln.strip().upper() == "MOTION"), None)
    if motion_line is None:
        raise MalformedFileError(path, "no MOTION section")
    tok = _Tokens(path, lines[:motion_line])
    joints = _parse_hierarchy(tok)
    if tok.pos != len(tok.items):
        raise MalformedFileError(path, "text after the hierarchy", tok.items[tok.pos][0])
    n_frames, frame_time = _motion_header(path, lines, motion_line)
    data = _frame_data(path, lines, motion_line + 3, n_frames, sum(len(j["channels"]) for j in joints))
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 0.01:  # 'Frame Time: 0.016667' means 60 fps
        fps = float(round(fps))
    return _to_motion(path, joints, data, fps, unit, up)


def _joint_translation(j: dict, data: np.ndarray, cols: dict[str, int]) -> np.ndarray:
    """A non-root joint's translation in its parent frame over time [T, 3] (see the module docstring)."""
    trans = np.tile(j["offset"], (len(data), 1))
    pos_cols = {axis: cols[c] for c, axis in _POS.items() if c in cols}
    if pos_cols and np.any(np.abs(data[:, list(pos_cols.values())]) > CONSTANT_TOLERANCE):
        for axis, c in pos_cols.items():
            trans[:, axis] = data[:, c]
    return trans


def _fold_translation(trans: np.ndarray) -> tuple[np.ndarray, float]:
    """The fixed offset standing in for a joint's translation track, and its largest distance from it."""
    offset = trans.mean(axis=0)
    return offset, float(np.linalg.norm(trans - offset, axis=1).max())


def _to_motion(path: Path, joints: list[dict], data: np.ndarray, fps: float, unit: str | None,
               up: str | None) -> Motion:
    col = 0
    skel_joints, angles, root_pos = [], [], np.zeros((len(data), 3))
    root_rot = np.tile(IDENTITY, (len(data), 1))
    moving: list[tuple[str, float]] = []
    constant = 0
    offsets = [j["offset"] for j in joints]
    for i, j in enumerate(joints):
        chans = j["channels"]
        cols = {c: col + k for k, c in enumerate(chans)}
        col += len(chans)
        rot_axes = "".join(_ROT[c] for c in chans if c in _ROT)
        ang = np.deg2rad(data[:, [cols[c] for c in chans if c in _ROT]])
        if j["parent"] < 0:
            for c, axis in _POS.items():
                if c in cols:
                    root_pos[:, axis] = data[:, cols[c]]
            root_pos += j["offset"]
            if rot_axes:
                root_rot = euler_to_quat(ang, rot_axes)
        else:
            if any(c in cols for c in _POS):
                offsets[i], deviation = _fold_translation(_joint_translation(j, data, cols))
                if deviation > CONSTANT_TOLERANCE:
                    moving.append((j["name"], deviation))
                else:
                    constant += 1
            angles.append(ang)
    for i, j in enumerate(joints):
        children = [offsets[k] for k, c in enumerate(joints) if c["parent"] == i]
        end = j["end"] if j["end"] is not None else bone_end_from_children(children)
        dofs = "".join(_ROT[c] for c in j["channels"] if c in _ROT) if j["parent"] >= 0 else ""
        offset = offsets[i] if j["parent"] >= 0 else j["offset"]
        skel_joints.append(Joint(j["name"], j["parent"], offset, IDENTITY, dofs,
                                 np.tile([-np.pi, np.pi], (len(dofs), 1)), end))
    skeleton = Skeleton(tuple(skel_joints), name=path.stem)
    angles_arr = np.concatenate(angles, axis=1) if angles else np.zeros((len(data), 0))
    motion = Motion(skeleton, fps, root_pos, root_rot, angles_arr, name=path.stem)
    if up is None:
        up = _infer_up(motion)
    height = standing_height(motion.global_positions()[..., "xyz".index(up)])
    inferred = unit is None
    try:
        unit = infer_unit(height) if unit is None else unit.lower()
        scale = unit_scale(unit)
    except ValueError as exc:
        raise MalformedFileError(path, str(exc)) from None
    notes = _translation_notes(constant, moving, scale)
    source = SourceInfo("bvh", unit, inferred, height * scale, notes)
    motion = Motion(skeleton.scaled(scale), fps, root_pos * scale, root_rot, angles_arr, name=path.stem,
                    source=source)
    if up == "y":
        t = len(data)
        motion = Motion(motion.skeleton, fps, quat_rotate(np.broadcast_to(Y_UP_TO_Z_UP, (t, 4)), motion.root_pos),
                        quat_mul(Y_UP_TO_Z_UP, motion.root_quat), angles_arr, name=path.stem, source=source)
    return motion


def _translation_notes(constant: int, moving: list[tuple[str, float]], scale: float) -> tuple[str, ...]:
    notes = []
    if constant:
        notes.append(f"{constant} non-root joints carry constant translation channels: read as their offsets")
    if moving:
        worst = max(moving, key=lambda m: m[1])
        notes.append(f"{len(moving)} non-root joints animate translation, folded into fixed offsets at their "
                     f"mean (largest deviation {worst[1] * scale * 100:.2f} cm, joint {worst[0]})")
    return tuple(notes)


def _infer_up(motion: Motion) -> str:
    """Y or Z: whichever axis the first pose spans most (a person is taller than wide on Y/Z)."""
    pos = motion.slice(0, 1).global_positions()[0]
    spans = np.ptp(pos, axis=0)
    return "y" if spans[1] >= spans[2] else "z"


def write_bvh(path: str | Path, motion: Motion, unit: str = "cm") -> None:
    """Write ``motion`` as BVH: Y up, lengths in ``unit`` (default centimeters), root position + ZYX
    rotation channels on every joint.

    Each joint's channels hold its full local rotation (rest x pose), so skeletons whose joints have
    rest rotations or fewer hinges (ASF) round-trip to the same global joint positions.
    """
    skel = motion.skeleton
    to_y_up = quat_conj(Y_UP_TO_Z_UP)
    per_meter = 1.0 / unit_scale(unit)
    # world-frame (BVH-frame) local rotations: rest * pose, root expressed Y up
    local = quat_mul(np.broadcast_to(skel.rest_quats, (motion.num_frames, skel.num_joints, 4)),
                     motion.local_quats())
    local[:, 0] = quat_mul(to_y_up, motion.root_quat)
    root_pos = quat_rotate(np.broadcast_to(to_y_up, (motion.num_frames, 4)), motion.root_pos) * per_meter
    eul = np.rad2deg(quat_to_euler(local, "zyx"))  # [T, J, 3]
    out = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        j = skel.joints[i]
        pad = "  " * depth
        out.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.append(f"{pad}{{")
        off = j.offset * per_meter if j.parent >= 0 else np.zeros(3)
        out.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        chans = "Xposition Yposition Zposition " if j.parent < 0 else ""
        out.append(f"{pad}  CHANNELS {6 if j.parent < 0 else 3} {chans}Zrotation Yrotation Xrotation")
        kids = skel.children(i)
        for k in kids:
            emit(k, depth + 1)
        if not kids:
            e = j.bone_end * per_meter
            out.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}",
                        f"{pad}  }}"])
        out.append(f"{pad}}}")

    emit(0, 0)
    out += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    for t in range(motion.num_frames):
        row = np.concatenate([root_pos[t], eul[t].reshape(-1)])
        out.append(" ".join(f"{v:.6f}" for v in row))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(out) + "\n")
