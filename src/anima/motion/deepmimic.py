"""DeepMimic motion format (JSON keyframes) with its character file (``humanoid3d.txt``).

Frame layout: ``[dt, root_pos(3), root_quat(4, wxyz), then per non-fixed joint in character order:
spherical -> quaternion (4), revolute -> angle (1)]``. Y up, meters; revolute joints turn about their
frame's Z axis. Spherical joints become three hinges ``zyx`` (twist-prone Y in the middle). Frame
durations may vary within a clip; the clip is resampled (slerp) to a uniform rate 1 / median(dt).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.motion.motion import Motion, SourceInfo
from anima.motion.rotations import (
    euler_to_quat,
    quat_continuous,
    quat_mul,
    quat_normalize,
    quat_rotate,
    slerp,
)
from anima.motion.skeleton import Joint, Skeleton, bone_end_from_children
from anima.motion.units import standing_height, unit_scale

SPHERICAL_AXES = "zyx"
Y_UP_TO_Z_UP = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])
_WIDTH = {"spherical": 4, "revolute": 1, "fixed": 0, "none": 0}


def _line_of(text: str, needle: str) -> int | None:
    idx = text.find(needle)
    return text.count("\n", 0, idx) + 1 if idx >= 0 else None


def read_character(path: str | Path) -> Skeleton:
    """The joint tree of a DeepMimic character file, joints in depth-first order (MuJoCo's order)."""
    skeleton = _read_character_in_file_order(path)
    return skeleton.reordered(skeleton.depth_first_order())


def _read_character_in_file_order(path: str | Path) -> Skeleton:
    """Joints in the file's ID order, which is the column order of its motion files."""
    path = Path(path)
    try:
        text = path.read_text()
        spec = json.loads(text)
        joints_spec = spec["Skeleton"]["Joints"]
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise MalformedFileError(path, f"invalid JSON: {exc.msg}", exc.lineno) from exc
    except (KeyError, TypeError):
        raise MalformedFileError(path, "no Skeleton.Joints in character file") from None
    shapes = {b["Name"]: b for b in spec.get("BodyDefs", [])}
    joints: list[Joint] = []
    for k, js in enumerate(joints_spec):
        line = _line_of(text, f'"ID": {k},')
        try:
            name, kind, parent = str(js["Name"]), js["Type"], int(js["Parent"])
            offset = np.array([js["AttachX"], js["AttachY"], js["AttachZ"]], dtype=float)
            theta = np.array([js["AttachThetaX"], js["AttachThetaY"], js["AttachThetaZ"]], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise MalformedFileError(path, f"joint {k} lacks Name/Type/Parent/Attach fields", line) from None
        if kind not in _WIDTH:
            raise MalformedFileError(path, f"joint {name}: unknown type {kind!r}", _line_of(text, f'"{kind}"'))
        if not (np.all(np.isfinite(offset)) and np.all(np.isfinite(theta))):
            raise MalformedFileError(path, f"joint {name}: non-finite Attach value", line)
        if (k == 0) != (parent < 0) or parent >= k:
            raise MalformedFileError(path, f"joint {name}: parent {parent} must be an earlier joint (root first)", line)
        if any(j.name == name for j in joints):
            raise MalformedFileError(path, f"joint name {name!r} used twice", line)
        dofs = SPHERICAL_AXES if kind == "spherical" else "z" if kind == "revolute" else ""
        if kind == "revolute":
            limits = np.array([[js.get("LimLow0", -np.pi), js.get("LimHigh0", np.pi)]], dtype=float)
        else:
            limits = np.tile([-np.pi, np.pi], (len(dofs), 1))
        rest = euler_to_quat(theta[::-1], "zyx")
        if not np.all(np.isfinite(limits)) or np.any(limits[:, 0] > limits[:, 1]):
            raise MalformedFileError(path, f"joint {name}: limits must be finite with low <= high", line)
        joints.append(Joint(name, parent, offset, rest, dofs, limits, np.zeros(3)))
    # bone ends: mean of child offsets; leaves reach through their body shape's center
    out = []
    for i, j in enumerate(joints):
        kids = [c.offset for c in joints if c.parent == i]
        if kids:
            end = bone_end_from_children(kids)
        else:
            b = shapes.get(j.name, {})
            end = 2.0 * np.array([b.get("AttachX", 0.0), b.get("AttachY", 0.0), b.get("AttachZ", 0.0)])
        out.append(Joint(j.name, j.parent, j.offset, j.rest_quat, j.dof_axes, j.limits, end))
    return Skeleton(tuple(out), name=path.stem)


def read_deepmimic(path: str | Path, character: str | Path, unit: str = "m") -> Motion:
    """Read a DeepMimic motion file with its character file (lengths in ``unit``, meters by default);
    joints come out in depth-first order."""
    path = Path(path)
    scale = unit_scale(unit)
    skeleton = _read_character_in_file_order(character).scaled(scale)
    kinds = ["spherical" if j.dof_axes == SPHERICAL_AXES else "revolute" if j.dof_axes else "none"
             for j in skeleton.joints]
    width = 8 + sum(_WIDTH[k] for k in kinds[1:])
    try:
        text = path.read_text()
        spec = json.loads(text)
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise MalformedFileError(path, f"invalid JSON: {exc.msg}", exc.lineno) from exc
    frames = spec.get("Frames") if isinstance(spec, dict) else None
    if not isinstance(frames, list) or len(frames) < 2:
        raise MalformedFileError(path, "no 'Frames' list of at least 2 frames", _line_of(text, '"Frames"'))
    frame_lines = _frame_lines(text, len(frames))
    data = _frame_values(path, frames, frame_lines, width)
    times = np.concatenate([[0.0], np.cumsum(data[:-1, 0])])
    columns = _quat_columns(kinds)
    _check_quaternions(path, data, [c for c, kind in zip(columns, kinds, strict=True) if kind == "spherical"],
                       frame_lines)
    local = np.tile([1.0, 0.0, 0.0, 0.0], (len(data), skeleton.num_joints, 1))
    for j, (kind, cols) in enumerate(zip(kinds, columns, strict=True)):
        if j and kind == "spherical":
            local[:, j] = quat_normalize(data[:, cols])
        elif j and kind == "revolute":
            local[:, j] = euler_to_quat(data[:, cols], "z")
    root_pos, root_quat = data[:, 1:4] * scale, quat_normalize(data[:, 4:8])
    dt = float(np.median(np.diff(times)))
    fps = 1.0 / dt
    if abs(fps - round(fps)) < 0.01:  # dt 0.033332 means 30 fps
        fps = float(round(fps))
    if np.ptp(np.diff(times)) > 1e-3 * dt:
        root_pos, root_quat, local = _uniform(times, dt, root_pos, root_quat, local)
    t = len(root_pos)
    root_pos = quat_rotate(np.broadcast_to(Y_UP_TO_Z_UP, (t, 4)), root_pos)
    root_quat = quat_mul(Y_UP_TO_Z_UP, root_quat)
    blank = Motion(skeleton, fps, root_pos, root_quat, np.zeros((t, skeleton.num_dofs)), name=path.stem,
                   cyclic=spec.get("Loop", "none") == "wrap")
    motion = blank.with_angles_from_quats(local)
    height = standing_height(motion.global_positions()[..., 2])
    return replace(motion, source=SourceInfo("deepmimic", unit, False, height)).depth_first()


def _frame_values(path: Path, frames: list, frame_lines: list[int | None], width: int) -> np.ndarray:
    """The [T, width] frame matrix, each row checked for length, numbers and positive durations."""
    data = np.empty((len(frames), width))
    for i, row in enumerate(frames):
        if not isinstance(row, list) or len(row) != width:
            n = len(row) if isinstance(row, list) else "no"
            raise MalformedFileError(path, f"frame {i} has {n} values, expected {width}", frame_lines[i])
        try:
            data[i] = np.array(row, dtype=float)
        except (TypeError, ValueError):
            raise MalformedFileError(path, f"frame {i} holds a non-number", frame_lines[i]) from None
        if not np.all(np.isfinite(data[i])):
            raise MalformedFileError(path, f"frame {i} holds NaN/inf", frame_lines[i])
        if i < len(frames) - 1 and data[i, 0] <= 0:  # the last frame's duration is never used
            raise MalformedFileError(path, f"frame {i} has duration {data[i, 0]:g}; durations must be positive",
                                     frame_lines[i])
    return data


def _check_quaternions(path: Path, data: np.ndarray, quat_cols: list[slice], frame_lines: list[int | None]) -> None:
    for cols in [slice(4, 8), *quat_cols]:
        zero = np.flatnonzero(np.linalg.norm(data[:, cols], axis=1) < 1e-9)
        if len(zero):
            raise MalformedFileError(path, f"frame {zero[0]} holds a zero quaternion", frame_lines[zero[0]])


def _quat_columns(kinds: list[str]) -> list[slice]:
    """Each joint's column slice in a frame (after dt, root position and root quaternion)."""
    out, col = [], 8
    for j, kind in enumerate(kinds):
        width = 0 if j == 0 else _WIDTH[kind]
        out.append(slice(col, col + width))
        col += width
    return out


def _uniform(times, dt, root_pos, root_quat, local):
    new_t = np.arange(0.0, times[-1] + 1e-9, dt)
    idx = np.clip(np.searchsorted(times, new_t, side="right") - 1, 0, len(times) - 2)
    w = (new_t - times[idx]) / (times[idx + 1] - times[idx])
    pos = (1 - w)[:, None] * root_pos[idx] + w[:, None] * root_pos[idx + 1]
    rq = quat_continuous(root_quat)
    lq = quat_continuous(local)
    return pos, slerp(rq[idx], rq[idx + 1], w), slerp(lq[idx], lq[idx + 1], w[:, None])


def _frame_lines(text: str, n: int) -> list[int | None]:
    """Line number of each frame's opening bracket inside "Frames" (best effort)."""
    start = text.find('"Frames"')
    lines: list[int | None] = []
    depth, line = 0, text.count("\n", 0, max(start, 0)) + 1
    for ch in text[max(start, 0):]:
        if ch == "\n":
            line += 1
        elif ch == "[":
            depth += 1
            if depth == 2:
                lines.append(line)
        elif ch == "]":
            depth -= 1
    lines += [None] * (n - len(lines))
    return lines
