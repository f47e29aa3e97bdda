"""Acclaim ASF (skeleton) / AMC (motion) reader, as used by the CMU mocap database.

Units: lengths and root translation x ``0.056444`` -> meters (inches scaled by 0.45, CMU FAQ); angles in
degrees. Y is up in the files; the root is rotated +90 deg about X so anima's world is Z up.
Bone frames: each bone's ``axis`` (Euler XYZ, degrees) gives its frame C in the global rest pose, and an
AMC rotation M (dof order rx, ry, rz -> R = Rz Ry Rx) acts in that frame: R_world = R_parent C_p^-1 C M.
So a joint's rest quaternion is C_parent^-1 C and its hinges are the reversed dof list (z, y, x).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.motion.motion import Motion, SourceInfo
from anima.motion.rotations import euler_to_quat, quat_conj, quat_mul, quat_rotate
from anima.motion.skeleton import Joint, Skeleton
from anima.motion.units import UNITS, standing_height, unit_scale

CMU_TO_METERS = UNITS["cmu"]
Y_UP_TO_Z_UP = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # +90 deg about X


def _floats(path: Path, lineno: int, tokens: list[str]) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        raise MalformedFileError(path, f"expected numbers, got {' '.join(tokens)!r}", lineno) from None
    if not np.all(np.isfinite(values)):
        raise MalformedFileError(path, "non-finite number (NaN/inf)", lineno)
    return values


def _numbers(path: Path, lineno: int, tokens: list[str], count: int, what: str) -> list[float]:
    """Exactly ``count`` finite numbers for the field ``what``."""
    if len(tokens) < count:
        raise MalformedFileError(path, f"{what} needs {count} numbers, got {len(tokens)}", lineno)
    return _floats(path, lineno, tokens[:count])


def _axis_quat(angles_deg: list[float], order: str) -> np.ndarray:
    """ASF 'axis' Euler angles: order "XYZ" means R = Rz Ry Rx (x applied first)."""
    order = order.lower()
    rad = np.deg2rad(angles_deg)
    return euler_to_quat(rad[::-1], order[::-1])


class _AsfBone:
    def __init__(self) -> None:
        self.name = ""
        self.direction = np.zeros(3)
        self.length = 0.0
        self.axis = np.array([1.0, 0.0, 0.0, 0.0])
        self.dofs: list[str] = []
        self.limits: list[tuple[float, float]] = []


def _bone_field(path: Path, lineno: int, tok: list[str], bone: _AsfBone, length_scale: float) -> None:
    """One ``key values...`` line of a bone block (limits are handled by the caller)."""
    key = tok[0]
    if key == "name":
        bone.name = tok[1]
    elif key == "direction":
        bone.direction = np.array(_numbers(path, lineno, tok[1:], 3, "direction"))
        if np.linalg.norm(bone.direction) < 1e-9:
            raise MalformedFileError(path, "bone direction is the zero vector", lineno)
    elif key == "length":
        length = _numbers(path, lineno, tok[1:], 1, "length")[0]
        if length <= 0:
            raise MalformedFileError(path, f"bone length must be positive, got {length:g}", lineno)
        bone.length = length * length_scale
    elif key == "axis":
        order = tok[4] if len(tok) > 4 else "XYZ"
        if sorted(order.upper()) != ["X", "Y", "Z"]:
            raise MalformedFileError(path, f"axis order must be a permutation of XYZ, got {order!r}", lineno)
        bone.axis = _axis_quat(_numbers(path, lineno, tok[1:4], 3, "axis"), order)
    elif key == "dof":
        bone.dofs = [d.lower() for d in tok[1:]]
        if any(d not in ("rx", "ry", "rz") for d in bone.dofs) or len(set(bone.dofs)) != len(bone.dofs):
            raise MalformedFileError(path, f"unsupported bone dof {tok[1:]} (distinct rx/ry/rz only)", lineno)


def _parse_bone_block(path: Path, lines: list[tuple[int, str]], length_scale: float) -> _AsfBone:
    bone = _AsfBone()
    in_limits = False
    for lineno, line in lines:
        tok = line.replace("(", " ").replace(")", " ").split()
        key = tok[0]
        if key == "limits":
            in_limits = True
            tok = tok[1:]
        elif in_limits and key[0] in "-0123456789.":
            pass
        else:
            in_limits = False
        if in_limits:
            if len(tok) != 2:
                raise MalformedFileError(path, "a limit needs (min max)", lineno)
            lo, hi = _floats(path, lineno, tok)
            if lo > hi:
                raise MalformedFileError(path, f"limit ({lo:g} {hi:g}) has min > max", lineno)
            bone.limits.append((lo, hi))
            continue
        _bone_field(path, lineno, tok, bone, length_scale)
    if not bone.name:
        raise MalformedFileError(path, "bone without a name", lines[0][0] if lines else None)
    if bone.dofs and len(bone.limits) not in (0, len(bone.dofs)):
        raise MalformedFileError(path, f"bone {bone.name}: {len(bone.limits)} limits for {len(bone.dofs)} dofs",
                                 lines[0][0])
    if bone.length <= 0:
        raise MalformedFileError(path, f"bone {bone.name} has no positive length", lines[0][0])
    return bone


def _root_field(path: Path, lineno: int, tok: list[str], axis_order: str,
                orientation: list[float]) -> tuple[str, list[float]]:
    """The root's axis order and orientation after one line of the ``:root`` section."""
    if tok[0] == "axis":
        axis_order = tok[1] if len(tok) > 1 else ""
        if sorted(axis_order.upper()) != ["X", "Y", "Z"]:
            raise MalformedFileError(path, f"root axis must be a permutation of XYZ, got {axis_order!r}", lineno)
    elif tok[0] == "orientation":
        orientation = _numbers(path, lineno, tok[1:], 3, "root orientation")
    return axis_order, orientation


def _scan_sections(path: Path, lines: list[tuple[int, str]], length_scale: float):
    """Root axis order and orientation, bones by name, and raw hierarchy lines of an ASF file."""
    section, bones, block, hierarchy = "", {}, None, []
    root_axis_order = "XYZ"
    root_orient = [0.0, 0.0, 0.0]
    for lineno, line in lines:
        if line.startswith(":"):
            section = line.split()[0][1:]
            continue
        if section == "root":
            root_axis_order, root_orient = _root_field(path, lineno, line.split(), root_axis_order, root_orient)
        elif section == "bonedata":
            if line == "begin":
                block = []
            elif line == "end":
                if block is None:
                    raise MalformedFileError(path, "'end' without 'begin'", lineno)
                bone = _parse_bone_block(path, block, length_scale)
                if bone.name in bones or bone.name == "root":
                    raise MalformedFileError(path, f"bone name {bone.name!r} used twice", lineno)
                bones[bone.name] = bone
                block = None
            elif block is not None:
                block.append((lineno, line))
        elif section == "hierarchy" and line not in ("begin", "end"):
            hierarchy.append((lineno, line.split()))
    if block is not None:
        raise MalformedFileError(path, "file ends inside a bone block", lines[-1][0] if lines else None)
    if not bones:
        raise MalformedFileError(path, "no :bonedata bones found")
    return root_axis_order, root_orient, bones, hierarchy


def _parent_map(path: Path, bones: dict, hierarchy: list) -> dict[str, str]:
    parent_of: dict[str, str] = {}
    for lineno, tok in hierarchy:
        for child in tok[1:]:
            if child not in bones:
                raise MalformedFileError(path, f"hierarchy names unknown bone {child!r}", lineno)
            if tok[0] != "root" and tok[0] not in bones:
                raise MalformedFileError(path, f"hierarchy names unknown bone {tok[0]!r}", lineno)
            parent_of[child] = tok[0]
    missing = sorted(set(bones) - set(parent_of))
    if missing:
        raise MalformedFileError(path, f"bones missing from :hierarchy: {missing}")
    return parent_of


def read_asf(path: str | Path, unit: str = "cmu") -> Skeleton:
    """Read an ASF skeleton (lengths in ``unit``, CMU's by default). Joint = bone (placed at the bone's
    start); root first."""
    path = Path(path)
    length_scale = unit_scale(unit)
    try:
        raw = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(raw) if ln.strip() and not ln.strip().startswith("#")]
    root_axis_order, root_orient, bones, hierarchy = _scan_sections(path, lines, length_scale)
    parent_of = _parent_map(path, bones, hierarchy)

    root_axis = _axis_quat(root_orient, root_axis_order)
    order: list[str] = []

    def visit(name: str) -> None:
        for child in [c for c, p in parent_of.items() if p == name]:
            order.append(child)
            visit(child)

    visit("root")
    frame = {"root": root_axis}
    joints = [Joint("root", -1, np.zeros(3), root_axis, "", np.zeros((0, 2)), np.zeros(3))]
    index = {"root": 0}
    for name in order:
        bone, pname = bones[name], parent_of[name]
        parent_frame = frame[pname]
        # joint (bone start) = parent's bone end; ASF directions are in the global rest frame
        start_world = bones[pname].direction * bones[pname].length if pname != "root" else np.zeros(3)
        offset = quat_rotate(quat_conj(parent_frame), start_world)
        rest = quat_mul(quat_conj(parent_frame), bone.axis)
        end_local = quat_rotate(quat_conj(bone.axis), bone.direction * bone.length)
        frame[name] = bone.axis
        dofs = "".join(d[1] for d in reversed(bone.dofs))  # rx ry rz -> hinges z, y, x
        limits = np.deg2rad(np.array(bone.limits[::-1], dtype=float)) if bone.limits else np.tile(
            [-np.pi, np.pi], (len(dofs), 1)
        )
        joints.append(Joint(name, index[pname], offset, rest, dofs, limits.reshape(-1, 2), end_local))
        index[name] = len(joints) - 1
    return Skeleton(tuple(joints), name=path.stem)


def _amc_frames(path: Path, raw: list[str], dof_count: dict[str, int],
                skeleton_name: str) -> list[tuple[int, dict[str, list[float]]]]:
    """(line of the frame number, values by bone) for each frame, in file order."""
    frames: list[tuple[int, dict[str, list[float]]]] = []
    current: dict[str, list[float]] | None = None
    start_line = 0
    next_number: int | None = None  # frames are numbered consecutively from the first (usually 1)
    for i, line in enumerate(raw):
        lineno, s = i + 1, line.strip()
        if not s or s.startswith("#") or s.startswith(":"):
            continue
        tok = s.split()
        if len(tok) == 1 and tok[0].isdigit():
            if current is not None:
                frames.append((start_line, current))
            number = int(tok[0])
            if next_number is not None and number != next_number:
                raise MalformedFileError(path, f"frame number {number} out of sequence (expected {next_number})",
                                         lineno)
            next_number = number + 1
            current, start_line = {}, lineno
            continue
        if current is None:
            raise MalformedFileError(path, f"data before the first frame number: {s[:40]!r}", lineno)
        bone = tok[0]
        if bone not in dof_count:
            raise MalformedFileError(path, f"unknown bone {bone!r} (not in skeleton {skeleton_name})", lineno)
        if bone in current:
            raise MalformedFileError(path, f"bone {bone} appears twice in one frame", lineno)
        want = 6 if bone == "root" else dof_count[bone]
        if len(tok) - 1 != want:
            raise MalformedFileError(path, f"bone {bone} has {len(tok) - 1} values, expected {want}", lineno)
        current[bone] = _floats(path, lineno, tok[1:])
    if current is not None:
        frames.append((start_line, current))
    if not frames:
        raise MalformedFileError(path, "no frames")
    return frames


def read_amc(path: str | Path, skeleton: Skeleton, fps: float = 120.0, unit: str = "cmu") -> Motion:
    """Read AMC frames for ``skeleton`` (from :func:`read_asf` with the same ``unit``). ``fps``: capture
    rate (CMU: 120, subjects 87-89: 60)."""
    path = Path(path)
    length_scale = unit_scale(unit)
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    try:
        raw = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise MalformedFileError(path, f"cannot read: {exc}") from exc
    names = skeleton.names
    dof_count = {j.name: len(j.dof_axes) for j in skeleton.joints}
    slices = dict(zip(names, skeleton.dof_slices, strict=True))
    frames = _amc_frames(path, raw, dof_count, skeleton.name)
    expected = {n for n, c in dof_count.items() if c} | {"root"}
    t = len(frames)
    root_pos, root_eul, angles = np.zeros((t, 3)), np.zeros((t, 3)), np.zeros((t, skeleton.num_dofs))
    for f, (lineno, values) in enumerate(frames):
        missing = expected - set(values)
        if missing:
            raise MalformedFileError(path, f"frame is missing bones {sorted(missing)} (truncated?)", lineno)
        root_pos[f] = np.array(values["root"][:3]) * length_scale
        root_eul[f] = values["root"][3:]
        for name in expected - {"root"}:
            angles[f, slices[name]] = np.deg2rad(values[name][::-1])
    # root: R = C_root * Rz Ry Rx (values rx ry rz), then Y-up -> Z-up
    root_local = euler_to_quat(np.deg2rad(root_eul[:, ::-1]), "zyx")
    root_quat = quat_mul(Y_UP_TO_Z_UP, quat_mul(skeleton.joints[0].rest_quat, root_local))
    root_pos = quat_rotate(np.broadcast_to(Y_UP_TO_Z_UP, (t, 4)), root_pos)
    motion = Motion(skeleton, fps, root_pos, root_quat, angles, name=path.stem)
    height = standing_height(motion.global_positions()[..., 2])
    return replace(motion, source=SourceInfo("asf/amc", unit, False, height))
