"""DeepMimic motion format (JSON keyframes) with its character file (``humanoid3d.txt``).

Frame layout: ``[dt, root_pos(3), root_quat(4, wxyz), then per non-fixed joint in character order:
spherical -> quaternion (4), revolute -> angle (1)]``. Y up, meters; revolute joints turn about their
frame's Z axis. Spherical joints become three hinges ``zyx`` (twist-prone Y in the middle). Frame
durations may vary within a clip; the clip is resampled (slerp) to a uniform rate 1 / median(dt).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.motion.motion import Motion
from anima.motion.rotations import (
    euler_to_quat,
    quat_continuous,
    quat_mul,
    quat_normalize,
    quat_rotate,
    slerp,
)
from anima.motion.skeleton import Joint, Skeleton, bone_end_from_children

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
    joints = []
    for k, js in enumerate(joints_spec):
        try:
            kind, parent = js["Type"], int(js["Parent"])
            offset = np.array([js["AttachX"], js["AttachY"], js["AttachZ"]], dtype=float)
            theta = np.array([js["AttachThetaX"], js["AttachThetaY"], js["AttachThetaZ"]], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise MalformedFileError(path, f"joint {k} lacks Type/Parent/Attach fields",
                                     _line_of(text, f'"ID": {k},')) from None
        if kind not in _WIDTH:
            raise MalformedFileError(path, f"joint {js.get('Name')}: unknown type {kind!r}",
                                     _line_of(text, f'"{kind}"'))
        dofs = SPHERICAL_AXES if kind == "spherical" else "z" if kind == "revolute" else ""
        if kind == "revolute":
            limits = np.array([[js.get("LimLow0", -np.pi), js.get("LimHigh0", np.pi)]], dtype=float)
        else:
            limits = np.tile([-np.pi, np.pi], (len(dofs), 1))
        rest = euler_to_quat(theta[::-1], "zyx")
        joints.append(Joint(js["Name"], parent, offset, rest, dofs, limits, np.zeros(3)))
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


def read_deepmimic(path: str | Path, character: str | Path) -> Motion:
    """Read a DeepMimic motion file with its character file; joints come out in depth-first order."""
    path = Path(path)
    skeleton = _read_character_in_file_order(character)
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
    if not isinstance(frames, list) or not frames:
        raise MalformedFileError(path, "no 'Frames' list")
    frame_lines = _frame_lines(text, len(frames))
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
    times = np.concatenate([[0.0], np.cumsum(data[:-1, 0])])
    if np.any(np.diff(times) <= 0):
        raise MalformedFileError(path, "frame durations must be positive")
    local = np.tile([1.0, 0.0, 0.0, 0.0], (len(data), skeleton.num_joints, 1))
    col = 8
    for j, kind in enumerate(kinds):
        if j == 0:
            continue
        if kind == "spherical":
            local[:, j] = quat_normalize(data[:, col:col + 4])
        elif kind == "revolute":
            local[:, j] = euler_to_quat(data[:, col:col + 1], "z")
        col += _WIDTH[kind]
    root_pos, root_quat = data[:, 1:4], quat_normalize(data[:, 4:8])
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
    return blank.with_angles_from_quats(local).depth_first()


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
