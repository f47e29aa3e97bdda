"""The design graph: a tree of joints with bounded attributes, and the edits that change it.

A :class:`Design` is a rooted tree. Node 0 is the root (the torso); every other node is a joint attached to
the end of its parent's bone, with its own bone (a capsule from the joint outwards) and motor. Each node
carries a normalised attribute vector ``z`` in ``[-1, 1]^A`` that :meth:`DesignSpace.physical` maps to
physical units (metres, newton-metres):

- bone vector: ``z * bone_max`` per coordinate (2 plane coordinates for planar envs, 3 for 3D), with
  lengths below ``min_bone`` stretched to ``min_bone`` (a zero-length capsule is not a valid geom);
- capsule radius in ``[radius_min, radius_max]`` (the root sphere's radius is ``root_scale`` times it);
- motor gear in ``[gear_min, gear_max]``.

Because attributes are clipped to ``[-1, 1]`` after every change and edits respect ``max_depth`` /
``max_children`` / ``max_nodes``, any action sequence yields a design that compiles (tested on 500).

Skeleton edits, one per node and applied simultaneously (Transform2Act, thesis ch. 3):
``NO_CHANGE`` (0), ``ADD_JOINT`` (1: a new child in the parent's lowest free slot, inheriting ``z``),
``DEL_JOINT`` (2: only for non-root leaves, and never the last joint). Invalid edits act as ``NO_CHANGE``;
the policy masks them out (see :meth:`Design.action_mask`).

A new child inherits its parent's attributes with its bone turned by the slot (:func:`child_attributes`):
slot 1 continues the parent's bone, slots 2 and 3 are tilted by +-``SIBLING_SPREAD`` (40 deg) away from it,
so siblings added in one step never start as coincident capsules.

Joint-specialised index: every node has a path code from the root, ``code(root) = 0``,
``code(child) = code(parent) * (max_children + 1) + slot`` with slots ``1..max_children``; it is stable
across designs (the same limb gets the same code whatever else changes), so per-joint weights can be keyed
on it. Codes are below ``(max_children + 1) ** (max_depth - 1)``.

Nodes are kept in depth-first order (children sorted by slot), root first.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from anima.errors import ConfigError, MalformedFileError

NO_CHANGE, ADD_JOINT, DEL_JOINT = 0, 1, 2
SKELETON_ACTIONS = 3
SIBLING_SPREAD = np.radians(40.0)  # tilt between the bones of siblings added from one parent


@dataclass(frozen=True)
class DesignSpace:
    """Bounds and structure limits of a family of designs (one per env)."""

    plane: str = field(default="xz", metadata={"help": "'xz' (side view), 'xy' (top view) or '3d'"})
    max_depth: int = field(default=4, metadata={"help": "tree levels counting the root (depths 0..max_depth-1)"})
    max_children: int = field(default=3, metadata={"help": "children per node"})
    max_nodes: int = field(default=20, metadata={"help": "nodes in a design, root included"})
    bone_max: float = field(default=0.5, metadata={"help": "bone coordinate bound (m)"})
    min_bone: float = field(default=0.08, metadata={"help": "shortest bone (m)"})
    radius_min: float = field(default=0.03, metadata={"help": "capsule radius lower bound (m)"})
    radius_max: float = field(default=0.08, metadata={"help": "capsule radius upper bound (m)"})
    root_scale: float = field(default=2.0, metadata={"help": "root sphere radius / node radius"})
    gear_min: float = field(default=20.0, metadata={"help": "motor gear lower bound (N m per unit control)"})
    gear_max: float = field(default=150.0, metadata={"help": "motor gear upper bound"})

    def __post_init__(self) -> None:
        bad = []
        if self.plane not in ("xz", "xy", "3d"):
            bad.append(f"plane must be xz, xy or 3d (got {self.plane!r})")
        if not 2 <= self.max_depth <= 6:
            bad.append("max_depth must be in [2, 6]")
        if not 1 <= self.max_children <= 4:
            bad.append("max_children must be in [1, 4]")
        if self.max_nodes < 2:
            bad.append("max_nodes must be >= 2")
        if not 0 < self.min_bone <= self.bone_max:
            bad.append("need 0 < min_bone <= bone_max")
        if not 0 < self.radius_min <= self.radius_max:
            bad.append("need 0 < radius_min <= radius_max")
        if not 0 < self.gear_min <= self.gear_max:
            bad.append("need 0 < gear_min <= gear_max")
        if bad:
            raise ConfigError("DesignSpace: " + "; ".join(bad))

    # -- derived sizes ---------------------------------------------------------------------------------
    @property
    def bone_dim(self) -> int:
        return 3 if self.plane == "3d" else 2

    @property
    def attr_dim(self) -> int:
        """Attributes per node: bone coordinates, radius, gear."""
        return self.bone_dim + 2

    @property
    def hinges_per_joint(self) -> int:
        """Hinges (and motors) per non-root joint: 1 in the plane, 2 in 3D (swing about z + lift)."""
        return 2 if self.plane == "3d" else 1

    @property
    def num_codes(self) -> int:
        return (self.max_children + 1) ** (self.max_depth - 1)

    # -- attribute mapping -----------------------------------------------------------------------------
    def bone_vector(self, z: np.ndarray) -> np.ndarray:
        """World-frame bone vector ``[3]`` (m) of one node's normalised attributes ``z[A]``."""
        b = np.clip(z[: self.bone_dim], -1.0, 1.0) * self.bone_max
        if self.plane == "xz":
            v = np.array([b[0], 0.0, b[1]])
        elif self.plane == "xy":
            v = np.array([b[0], b[1], 0.0])
        else:
            v = np.array(b, dtype=float)
        length = float(np.linalg.norm(v))
        if length < self.min_bone:
            if length < 1e-6:
                v = np.array([0.0, 0.0, -1.0]) if self.plane != "xy" else np.array([-1.0, 0.0, 0.0])
                length = 1.0
            v = v * (self.min_bone / length)
        return v

    def radius(self, z: np.ndarray) -> float:
        t = (float(np.clip(z[self.bone_dim], -1, 1)) + 1.0) / 2.0
        return self.radius_min + t * (self.radius_max - self.radius_min)

    def gear(self, z: np.ndarray) -> float:
        t = (float(np.clip(z[self.bone_dim + 1], -1, 1)) + 1.0) / 2.0
        return self.gear_min + t * (self.gear_max - self.gear_min)

    def physical(self, z: np.ndarray) -> dict[str, Any]:
        """``{'bone': [3] m, 'radius': m, 'gear': N m}`` of one node."""
        return {"bone": self.bone_vector(z).tolist(), "radius": self.radius(z), "gear": self.gear(z)}

    def normalized_bone(self, bone_xyz: np.ndarray) -> np.ndarray:
        """Inverse of the bone mapping for a world-frame vector (used to write initial designs in metres)."""
        b = np.asarray(bone_xyz, float)
        coords = {"xz": b[[0, 2]], "xy": b[[0, 1]], "3d": b}[self.plane]
        return np.clip(coords / self.bone_max, -1.0, 1.0)


@dataclass
class Design:
    """A tree of joints. ``parent[i]`` (-1 for the root), ``slot[i]`` (1..max_children; 0 for the root),
    ``attrs[i]`` normalised attributes ``[A]`` in ``[-1, 1]``; nodes in depth-first order, root first."""

    space: DesignSpace
    parent: list[int]
    slot: list[int]
    attrs: np.ndarray

    def __post_init__(self) -> None:
        self.attrs = np.clip(np.asarray(self.attrs, np.float32).reshape(len(self.parent), self.space.attr_dim),
                             -1.0, 1.0)
        self.validate()

    # -- structure -------------------------------------------------------------------------------------
    @property
    def num_nodes(self) -> int:
        return len(self.parent)

    @property
    def num_joints(self) -> int:
        """Non-root joints (each has ``hinges_per_joint`` motors)."""
        return self.num_nodes - 1

    def children(self, i: int) -> list[int]:
        return [j for j, p in enumerate(self.parent) if p == i]

    def depth(self) -> np.ndarray:
        d = np.zeros(self.num_nodes, np.int64)
        for i in range(1, self.num_nodes):
            d[i] = d[self.parent[i]] + 1
        return d

    def codes(self) -> np.ndarray:
        """Path codes (see the module docstring): ``[n]`` int64."""
        base = self.space.max_children + 1
        c = np.zeros(self.num_nodes, np.int64)
        for i in range(1, self.num_nodes):
            c[i] = c[self.parent[i]] * base + self.slot[i]
        return c

    def num_children(self) -> np.ndarray:
        n = np.zeros(self.num_nodes, np.int64)
        for p in self.parent[1:]:
            n[p] += 1
        return n

    def validate(self) -> None:
        """Raise MalformedFileError if the arrays do not describe a valid tree within the space's limits."""
        s, n = self.space, len(self.parent)
        if n < 1 or self.parent[0] != -1 or len(self.slot) != n:
            raise MalformedFileError("<design>", "node 0 must be the root (parent -1) and slot/parent sizes match")
        if n > s.max_nodes:
            raise MalformedFileError("<design>", f"{n} nodes > max_nodes {s.max_nodes}")
        seen = set()
        for i in range(1, n):
            p = self.parent[i]
            if not 0 <= p < i:
                raise MalformedFileError("<design>", f"node {i} has parent {p}; parents must come first")
            if not 1 <= self.slot[i] <= s.max_children or (p, self.slot[i]) in seen:
                raise MalformedFileError("<design>", f"node {i} has a bad or duplicate slot {self.slot[i]}")
            seen.add((p, self.slot[i]))
        if n > 1 and int(self.depth().max()) > s.max_depth - 1:
            raise MalformedFileError("<design>", f"deeper than max_depth {s.max_depth}")
        if not np.isfinite(self.attrs).all():
            raise MalformedFileError("<design>", "non-finite attributes")

    # -- edits -----------------------------------------------------------------------------------------
    def action_mask(self) -> np.ndarray:
        """``[n, 3]`` bool: which of NO_CHANGE / ADD_JOINT / DEL_JOINT each node may take now."""
        s = self.space
        depth, nch = self.depth(), self.num_children()
        mask = np.zeros((self.num_nodes, SKELETON_ACTIONS), bool)
        mask[:, NO_CHANGE] = True
        mask[:, ADD_JOINT] = (depth < s.max_depth - 1) & (nch < s.max_children) & (self.num_nodes < s.max_nodes)
        mask[1:, DEL_JOINT] = (nch[1:] == 0) & (self.num_joints > 1)
        return mask

    def apply_skeleton(self, actions: np.ndarray) -> Design:
        """A new design after one simultaneous edit per node (``actions[n]`` in {0, 1, 2}).

        Deletions go first (in node order, skipped when they would remove the last joint), then additions
        (in node order, skipped at ``max_nodes``); a node that adds keeps its place, its new child takes the
        lowest free slot and copies its attributes.
        """
        actions = np.asarray(actions, np.int64).reshape(-1)
        if actions.shape[0] != self.num_nodes:
            raise ValueError(f"need {self.num_nodes} skeleton actions, got {actions.shape[0]}")
        mask = self.action_mask()
        ok = mask[np.arange(self.num_nodes), np.clip(actions, 0, SKELETON_ACTIONS - 1)] & (actions >= 0) & (
            actions < SKELETON_ACTIONS)
        act = np.where(ok, actions, NO_CHANGE)
        # an explicit node table: (parent key, slot, attrs); keys are the original indices or new ones
        nodes: dict[int, tuple[int, int, np.ndarray]] = {
            i: (self.parent[i], self.slot[i], self.attrs[i].copy()) for i in range(self.num_nodes)
        }
        joints = self.num_joints
        for i in range(1, self.num_nodes):
            if act[i] == DEL_JOINT and joints > 1:
                del nodes[i]
                joints -= 1
        next_key = self.num_nodes
        for i in range(self.num_nodes):
            if act[i] != ADD_JOINT or i not in nodes or len(nodes) >= self.space.max_nodes:
                continue
            used = {sl for (p, sl, _) in nodes.values() if p == i}
            free = [k for k in range(1, self.space.max_children + 1) if k not in used]
            if free:
                nodes[next_key] = (i, free[0], child_attributes(self.space, nodes[i][2], free[0]))
                next_key += 1
        return _from_table(self.space, nodes)

    def apply_attributes(self, delta: np.ndarray) -> Design:
        """``z <- clip(z + delta, -1, 1)``; ``delta`` is ``[n, A]``."""
        delta = np.nan_to_num(np.asarray(delta, np.float32).reshape(self.num_nodes, self.space.attr_dim))
        return Design(self.space, list(self.parent), list(self.slot), np.clip(self.attrs + delta, -1, 1))

    # -- summaries and files ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """Body summary: joints, depth, motors, total bone length (m), mean radius (m), mean gear."""
        s = self.space
        bones = [float(np.linalg.norm(s.bone_vector(z))) for z in self.attrs[1:]]
        return {
            "num_joints": self.num_joints,
            "num_nodes": self.num_nodes,
            "depth": int(self.depth().max()),
            "num_motors": self.num_joints * s.hinges_per_joint,
            "total_bone_length_m": round(float(sum(bones)), 4),
            "mean_radius_m": round(float(np.mean([s.radius(z) for z in self.attrs[1:]])) if bones else 0.0, 4),
            "mean_gear": round(float(np.mean([s.gear(z) for z in self.attrs[1:]])) if bones else 0.0, 2),
            "root_radius_m": round(s.root_scale * s.radius(self.attrs[0]), 4),
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": "anima.design/1",
            "space": asdict(self.space),
            "parent": list(map(int, self.parent)),
            "slot": list(map(int, self.slot)),
            "attrs": np.round(self.attrs.astype(float), 6).tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | Path = "<design>") -> Design:
        try:
            space = DesignSpace(**data["space"])
            return cls(space, [int(p) for p in data["parent"]], [int(s) for s in data["slot"]],
                       np.asarray(data["attrs"], np.float32))
        except MalformedFileError as exc:
            raise MalformedFileError(source, exc.reason) from exc
        except (KeyError, TypeError, ValueError) as exc:
            raise MalformedFileError(source, f"not a design: {exc}") from exc

    def save_json(self, path: str | Path) -> None:
        from anima.atomic import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load_json(cls, path: str | Path) -> Design:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise MalformedFileError(path, f"cannot read design JSON: {exc}") from exc
        if not isinstance(data, dict):
            raise MalformedFileError(path, "a design JSON holds an object")
        return cls.from_dict(data, source=path)

    def copy(self) -> Design:
        return Design(self.space, list(self.parent), list(self.slot), self.attrs.copy())


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` turned by ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1 - c)


def tilt_axis(space: DesignSpace, bone: np.ndarray) -> np.ndarray:
    """The unit axis that bends ``bone`` within the design's world: the plane normal for planar spaces;
    in 3D the horizontal axis perpendicular to the bone (x when the bone is vertical)."""
    if space.plane == "xz":
        return np.array([0.0, 1.0, 0.0])
    if space.plane == "xy":
        return np.array([0.0, 0.0, 1.0])
    axis = np.cross(bone, [0.0, 0.0, 1.0])
    n = float(np.linalg.norm(axis))
    return axis / n if n > 1e-6 * max(float(np.linalg.norm(bone)), 1e-9) else np.array([1.0, 0.0, 0.0])


def child_attributes(space: DesignSpace, parent_z: np.ndarray, slot: int) -> np.ndarray:
    """Attributes of a new child in ``slot``: the parent's, with the bone tilted by the slot (slot 1: not
    tilted; slot 2: +SIBLING_SPREAD; slot 3: -SIBLING_SPREAD; slot 4: +2 SIBLING_SPREAD)."""
    z = np.array(parent_z, np.float32, copy=True)
    if slot <= 1:
        return z
    angle = SIBLING_SPREAD * (slot // 2) * (1 if slot % 2 == 0 else -1)
    bone = space.bone_vector(z)
    z[: space.bone_dim] = space.normalized_bone(_rotate(bone, tilt_axis(space, bone), angle))
    return z


def _from_table(space: DesignSpace, nodes: dict[int, tuple[int, int, np.ndarray]]) -> Design:
    """Depth-first (slot-sorted) renumbering of a node table keyed by arbitrary ids (root key 0)."""
    kids: dict[int, list[tuple[int, int]]] = {}
    for key, (p, sl, _) in nodes.items():
        if p >= 0:
            kids.setdefault(p, []).append((sl, key))
    order, stack = [], [0]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(key for _, key in sorted(kids.get(k, []), reverse=True))
    new = {k: i for i, k in enumerate(order)}
    parent = [-1 if nodes[k][0] < 0 else new[nodes[k][0]] for k in order]
    slot = [nodes[k][1] for k in order]
    attrs = np.stack([nodes[k][2] for k in order])
    return Design(space, parent, slot, attrs)


def make_design(space: DesignSpace, limbs: list[tuple[int, list[float]]], root_radius: float = 0.1,
                radius: float = 0.05, gear: float = 80.0) -> Design:
    """A design from ``(parent, bone_xyz_m)`` limbs in node order (slots assigned in order); physical units.

    ``root_radius`` (m) is the root sphere; ``radius`` (m) and ``gear`` apply to every limb.
    """
    def z_of(bone: np.ndarray | None, r: float) -> np.ndarray:
        z = np.zeros(space.attr_dim, np.float32)
        if bone is not None:
            z[: space.bone_dim] = space.normalized_bone(bone)
        z[space.bone_dim] = 2 * (r - space.radius_min) / (space.radius_max - space.radius_min) - 1
        z[space.bone_dim + 1] = 2 * (gear - space.gear_min) / (space.gear_max - space.gear_min) - 1
        return z

    parent, slot, attrs = [-1], [0], [z_of(np.array([0.0, 0.0, -0.3]), root_radius / space.root_scale)]
    used: dict[int, int] = {}
    for p, bone in limbs:
        used[p] = used.get(p, 0) + 1
        parent.append(p)
        slot.append(used[p])
        attrs.append(z_of(np.asarray(bone, float), radius))
    nodes = {i: (parent[i], slot[i], attrs[i]) for i in range(len(parent))}
    return _from_table(space, nodes)


def random_design(space: DesignSpace, rng: np.random.Generator, skeleton_steps: int = 5,
                  start: Design | None = None) -> Design:
    """A design from ``skeleton_steps`` uniformly random valid edits (from ``start`` or a root with one joint)
    followed by uniformly random attributes: what random graph search samples."""
    d = start.copy() if start is not None else make_design(space, [(0, [0.0, 0.0, -0.3])])
    for _ in range(skeleton_steps):
        mask = d.action_mask()
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in mask])
        d = d.apply_skeleton(acts)
    return Design(space, d.parent, d.slot, rng.uniform(-1, 1, size=d.attrs.shape).astype(np.float32))
