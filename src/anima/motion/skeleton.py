"""The skeleton: a tree of joints, each with a rest transform and hinge degrees of freedom.

Conventions (shared by every reader and by the MuJoCo builder):
- Joint ``j`` sits at ``offset[j]`` (meters) in its parent's frame; its frame is rotated by
  ``rest_quat[j]`` (w, x, y, z) from the parent's frame at zero pose.
- Its pose rotation is the product of hinge rotations about ``dof_axes[j]`` (a string such as "zyx",
  axes of the joint's own frame), **first axis outermost**: R = R_a0(theta_0) R_a1(theta_1) ...
  This is MuJoCo's order for consecutive hinges in one body, so angles map to qpos one to one.
- The root joint (index 0) has no hinges: its pose is the motion's root translation and quaternion.
- ``bone_end[j]`` is the end of the joint's bone in its own frame (where the capsule ends).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from anima.motion.rotations import quat_conj, quat_mul, quat_rotate


@dataclass(frozen=True)
class Joint:
    name: str
    parent: int
    offset: np.ndarray  # (3,) meters, in parent frame
    rest_quat: np.ndarray  # (4,) wxyz, parent frame -> joint frame at zero pose
    dof_axes: str = ""  # e.g. "zyx"; first outermost
    limits: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (k, 2) radians
    bone_end: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) meters, joint frame


@dataclass(frozen=True)
class Skeleton:
    joints: tuple[Joint, ...]
    name: str = "skeleton"

    def __post_init__(self) -> None:
        for i, j in enumerate(self.joints):
            if (i == 0) != (j.parent < 0) or j.parent >= i:
                raise ValueError(f"joint {j.name!r}: joints must be topologically ordered with root first")
            if len(j.limits) != len(j.dof_axes):
                raise ValueError(f"joint {j.name!r}: {len(j.limits)} limits for dofs {j.dof_axes!r}")

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    @property
    def offsets(self) -> np.ndarray:
        return np.stack([j.offset for j in self.joints])

    @property
    def rest_quats(self) -> np.ndarray:
        return np.stack([j.rest_quat for j in self.joints])

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def num_dofs(self) -> int:
        """Hinge DoFs (the root's 6 are not included)."""
        return sum(len(j.dof_axes) for j in self.joints)

    @property
    def dof_slices(self) -> list[slice]:
        """For each joint, its slice into the flat angle vector."""
        out, start = [], 0
        for j in self.joints:
            out.append(slice(start, start + len(j.dof_axes)))
            start += len(j.dof_axes)
        return out

    @property
    def dof_names(self) -> list[str]:
        """Flat DoF names ``<joint>_<axis>`` in angle-vector order."""
        return [f"{j.name}_{a}" for j in self.joints for a in j.dof_axes]

    @property
    def dof_limits(self) -> np.ndarray:
        lims = [j.limits for j in self.joints if len(j.dof_axes)]
        return np.concatenate(lims) if lims else np.zeros((0, 2))

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r} in skeleton {self.name!r}; joints: {self.names}") from None

    def children(self, i: int) -> list[int]:
        return [k for k, j in enumerate(self.joints) if j.parent == i]

    def depth_first_order(self) -> list[int]:
        """Joint indices in depth-first pre-order (children in their listed order): MuJoCo's body and
        qpos order for a tree built from this skeleton."""
        order, stack = [], [0]
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(self.children(i)))
        return order

    def reordered(self, order: list[int]) -> Skeleton:
        """The same tree with joints listed in ``order`` (which must keep parents before children)."""
        new = {old: k for k, old in enumerate(order)}
        joints = tuple(replace(self.joints[old], parent=new[self.joints[old].parent] if k else -1)
                       for k, old in enumerate(order))
        return Skeleton(joints, name=self.name)

    def rest_positions(self) -> np.ndarray:
        """Joint positions [J, 3] at zero pose with the root at the origin, in the root frame."""
        pos = np.zeros((self.num_joints, 3))
        rot = np.zeros((self.num_joints, 4))
        for i, j in enumerate(self.joints):
            if j.parent < 0:
                rot[i] = j.rest_quat
                continue
            pos[i] = pos[j.parent] + quat_rotate(rot[j.parent], j.offset)
            rot[i] = quat_mul(rot[j.parent], j.rest_quat)
        return pos

    def subset(self, keep: list[str], locked: tuple[str, ...] = ()) -> Skeleton:
        """A reduced skeleton holding only the joints in ``keep`` (root always kept).

        A removed joint's rest transform is folded into its kept descendants (exact while the removed
        joint's hinges sit at zero). Joints in ``locked`` stay as bodies but lose their hinges.
        """
        keep_set = set(keep) | {self.joints[0].name}
        unknown = keep_set - set(self.names)
        if unknown:
            raise KeyError(f"unknown joints {sorted(unknown)} for skeleton {self.name!r}")
        new_index: dict[int, int] = {}
        # For each original joint: (nearest kept ancestor-or-self in new indexing, transform from it)
        chain_pos: dict[int, np.ndarray] = {}
        chain_rot: dict[int, np.ndarray] = {}
        kept_anchor: dict[int, int] = {}
        joints: list[Joint] = []
        for i, j in enumerate(self.joints):
            if j.parent < 0:
                anchor, pos, rot = -1, j.offset, j.rest_quat
            else:
                p = j.parent
                anchor = kept_anchor[p]
                # transform of this joint's frame relative to the anchor frame
                pos = chain_pos[p] + quat_rotate(chain_rot[p], j.offset)
                rot = quat_mul(chain_rot[p], j.rest_quat)
            if j.name in keep_set:
                new_index[i] = len(joints)
                dofs = "" if j.name in locked else j.dof_axes
                limits = np.zeros((0, 2)) if j.name in locked else j.limits
                joints.append(
                    Joint(j.name, new_index.get(anchor, -1) if anchor >= 0 else -1, pos, rot, dofs, limits,
                          j.bone_end)
                )
                kept_anchor[i] = i
                chain_pos[i] = np.zeros(3)
                chain_rot[i] = np.array([1.0, 0.0, 0.0, 0.0])
            else:
                kept_anchor[i] = anchor
                chain_pos[i] = pos
                chain_rot[i] = rot
        # A kept joint whose only kept child came through removed joints gets its bone end there.
        fixed = []
        for i, j in enumerate(joints):
            kids = [k for k in joints if k.parent == i]
            if len(kids) == 1 and np.linalg.norm(j.bone_end) < 1e-9:
                j = Joint(j.name, j.parent, j.offset, j.rest_quat, j.dof_axes, j.limits, kids[0].offset)
            fixed.append(j)
        return Skeleton(tuple(fixed), name=self.name)

    def scaled(self, factor: float) -> Skeleton:
        return Skeleton(
            tuple(
                Joint(j.name, j.parent, j.offset * factor, j.rest_quat, j.dof_axes, j.limits, j.bone_end * factor)
                for j in self.joints
            ),
            name=self.name,
        )

    def leg_length(self) -> float:
        """Length (m) of the longest bone chain from the root to a joint named like a foot/ankle.

        Used to scale root paths when retargeting. Falls back to the longest root-to-joint chain.
        """
        depth = np.zeros(self.num_joints)
        for i, j in enumerate(self.joints):
            if j.parent >= 0:
                depth[i] = depth[j.parent] + np.linalg.norm(j.offset)
        feet = [i for i, n in enumerate(self.names) if re.search("foot|ankle", n, re.IGNORECASE)]
        return float(max(depth[feet]) if feet else depth.max())


def bone_end_from_children(offsets: list[np.ndarray]) -> np.ndarray:
    """Where a bone ends given its children's offsets: the farthest child (twist and share bones sit
    close to the joint), or the mean when several children are about equally far (a chest)."""
    if not offsets:
        return np.zeros(3)
    lengths = np.array([np.linalg.norm(o) for o in offsets])
    far = [o for o, n in zip(offsets, lengths, strict=True) if n >= 0.8 * lengths.max()]
    return np.mean(far, axis=0)


def relative_rest(parent_quat: np.ndarray, child_quat: np.ndarray) -> np.ndarray:
    """Rest quaternion of a child joint given both frames in a common (world) frame."""
    return quat_mul(quat_conj(parent_quat), child_quat)
