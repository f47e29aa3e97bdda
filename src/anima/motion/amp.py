"""Motion files of the AMP/ASE family: poselib ``SkeletonMotion`` / ``SkeletonState`` dicts saved as ``.npy``.

Layout (``np.load(path, allow_pickle=True).item()``): ``rotation['arr']`` [T, J, 4] (or [J, 4] for a
single ``SkeletonState`` pose) quaternions in (x, y, z, w) order, local to the parent when ``is_local``
and global otherwise; ``root_translation['arr']`` [T, 3]; ``skeleton_tree`` with ``node_names``,
``parent_indices['arr']`` and ``local_translation['arr']`` [J, 3]; ``fps``. Z up (Isaac Gym). The length
unit is inferred from the standing height (the AMP humanoid is in meters, poselib's CMU T-pose in CMU
units) unless given. Every joint but the root becomes three hinges ``zyx``, as a free 3D rotation.

The pickle inside is read with an unpickler that only builds ``OrderedDict`` and numpy arrays, so a
hostile file cannot run code.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from anima.errors import MalformedFileError
from anima.motion.motion import DEFAULT_FPS, Motion, SourceInfo
from anima.motion.rotations import quat_conj, quat_mul, quat_normalize
from anima.motion.skeleton import Joint, Skeleton, bone_end_from_children
from anima.motion.units import infer_unit, standing_height, unit_scale

FREE_AXES = "zyx"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
_SAFE_GLOBALS = {
    ("collections", "OrderedDict"), ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
}  # fmt: skip


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _SAFE_GLOBALS:
            raise pickle.UnpicklingError(f"refusing to build {module}.{name}")
        return super().find_class(module, name)


def _load_state(path: Path) -> dict:
    """The pickled dict inside an object-array ``.npy`` file."""
    try:
        with path.open("rb") as f:
            major, _minor = np.lib.format.read_magic(f)
            read_header = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
            _shape, _fortran, dtype = read_header(f)
            if dtype != np.dtype(object):
                raise MalformedFileError(path, f"expected a pickled SkeletonMotion dict, found a {dtype} array")
            state = _SafeUnpickler(f).load()
    except MalformedFileError:
        raise
    except (OSError, ValueError, EOFError, pickle.UnpicklingError, AttributeError) as exc:
        raise MalformedFileError(path, f"not a readable poselib .npy file: {exc}") from exc
    if isinstance(state, np.ndarray) and state.shape == ():
        state = state.item()
    if not isinstance(state, dict):
        raise MalformedFileError(path, f"expected a dict inside the .npy, found {type(state).__name__}")
    return state


def _array(path: Path, state: dict, *keys: str) -> np.ndarray:
    """A numeric field such as ``state['rotation']['arr']``, checked finite."""
    node: Any = state
    for key in keys:
        if not isinstance(node, dict) or key not in node:
            raise MalformedFileError(path, f"missing field {'.'.join(keys)}")
        node = node[key]
    try:
        arr = np.asarray(node, dtype=np.float64)
    except (TypeError, ValueError):
        raise MalformedFileError(path, f"field {'.'.join(keys)} is not numeric") from None
    if not np.all(np.isfinite(arr)):
        raise MalformedFileError(path, f"field {'.'.join(keys)} holds NaN/inf")
    return arr


def _tree(path: Path, state: dict) -> tuple[list[str], np.ndarray, np.ndarray]:
    tree = state.get("skeleton_tree")
    if not isinstance(tree, dict) or "node_names" not in tree:
        raise MalformedFileError(path, "missing field skeleton_tree.node_names")
    names = [str(n) for n in tree["node_names"]]
    parents = _array(path, tree, "parent_indices", "arr")
    offsets = _array(path, tree, "local_translation", "arr")
    j = len(names)
    if parents.shape != (j,) or offsets.shape != (j, 3):
        raise MalformedFileError(path, f"skeleton_tree: {j} names, parents {parents.shape}, "
                                       f"local_translation {offsets.shape}")
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise MalformedFileError(path, f"joint name {duplicate!r} used twice")
    for i, p in enumerate(parents):
        if (i == 0) != (p < 0) or p >= i or p != int(p):
            raise MalformedFileError(path, f"joint {names[i]!r}: parent index {p:g} (must precede it; root first)")
    return names, parents.astype(int), offsets


def _rotations(path: Path, state: dict, parents: np.ndarray) -> np.ndarray:
    """Local joint rotations [T, J, 4] wxyz."""
    xyzw = _array(path, state, "rotation", "arr")
    if xyzw.ndim == 2:  # a SkeletonState: one pose
        xyzw = xyzw[None]
    if xyzw.ndim != 3 or xyzw.shape[1:] != (len(parents), 4):
        raise MalformedFileError(path, f"rotation has shape {xyzw.shape}, expected [T, {len(parents)}, 4]")
    norms = np.linalg.norm(xyzw, axis=-1)
    if np.any(norms < 1e-6):
        raise MalformedFileError(path, "rotation holds a zero quaternion")
    quats = quat_normalize(xyzw[..., [3, 0, 1, 2]])
    if state.get("is_local", True):
        return quats
    local = quats.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            local[:, i] = quat_mul(quat_conj(quats[:, p]), quats[:, i])
    return local


def read_amp_npy(path: str | Path, unit: str | None = None) -> Motion:
    """Read a poselib ``SkeletonMotion`` (or single-pose ``SkeletonState``) ``.npy`` into a Motion."""
    path = Path(path)
    state = _load_state(path)
    names, parents, offsets = _tree(path, state)
    local = _rotations(path, state, parents)
    t = len(local)
    root_pos = _array(path, state, "root_translation", "arr").reshape(-1, 3)
    if len(root_pos) != t:
        raise MalformedFileError(path, f"root_translation has {len(root_pos)} frames, rotation has {t}")
    notes: tuple[str, ...] = ()
    if "fps" in state:
        fps = float(_array(path, state, "fps"))
        if fps <= 0:
            raise MalformedFileError(path, f"fps must be positive, got {fps:g}")
    else:
        fps, notes = DEFAULT_FPS, ("a single pose (SkeletonState): no frame rate in the file",)
    joints = []
    for i, (name, p) in enumerate(zip(names, parents, strict=True)):
        kids = [offsets[k] for k in range(len(names)) if parents[k] == i]
        dofs = FREE_AXES if p >= 0 else ""
        joints.append(Joint(name, int(p), offsets[i] if p >= 0 else np.zeros(3), IDENTITY, dofs,
                            np.tile([-np.pi, np.pi], (len(dofs), 1)), bone_end_from_children(kids)))
    skeleton = Skeleton(tuple(joints), name=path.stem)
    blank = Motion(skeleton, fps, root_pos, local[:, 0], np.zeros((t, skeleton.num_dofs)), name=path.stem)
    motion = blank.with_angles_from_quats(local)
    # the largest extent on any axis: poselib T-poses of Y-up rigs lie on their back in the Z-up world
    positions = motion.global_positions()
    height = max(standing_height(positions[..., axis]) for axis in range(3))
    inferred = unit is None
    try:
        unit = infer_unit(height) if unit is None else unit.lower()
        scale = unit_scale(unit)
    except ValueError as exc:
        raise MalformedFileError(path, str(exc)) from None
    source = SourceInfo("amp-npy", unit, inferred, height * scale, notes)
    return Motion(skeleton.scaled(scale), fps, motion.root_pos * scale, motion.root_quat, motion.angles,
                  name=path.stem, source=source).depth_first()
