"""Motion -> joint coordinates of a humanoid, and retargeting any humanoid clip onto any humanoid skeleton."""

from __future__ import annotations

import itertools
from dataclasses import replace

import mujoco
import numpy as np

from anima.errors import ConfigError
from anima.humanoid.joint_map import RoleMatch, joint_map_between, match_roles
from anima.humanoid.solve import END, Segment, kabsch, solve_directions
from anima.motion.motion import Motion
from anima.motion.rotations import project_to_axes, quat_angle, quat_conj, quat_mul, quat_rotate, quat_to_euler
from anima.motion.skeleton import Skeleton


def motion_to_qpos(motion: Motion) -> np.ndarray:
    """qpos [T, 7 + D] of the humanoid built from ``motion.skeleton``: root position, root quaternion
    (wxyz), then hinge angles in skeleton DoF order."""
    return np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)


def qpos_to_qvel(model: mujoco.MjModel, qpos: np.ndarray, fps: float) -> np.ndarray:
    """qvel [T, nv] by finite differences with MuJoCo's own manifold difference (so the free joint's
    linear velocity is in world and its angular velocity in the root's local frame, as in qvel).

    Central differences inside the clip, one-sided at the ends.
    """
    t = len(qpos)
    qvel = np.zeros((t, model.nv))
    if t < 2:
        return qvel
    dt = 1.0 / fps
    fwd = np.zeros((t - 1, model.nv))
    for i in range(t - 1):
        mujoco.mj_differentiatePos(model, fwd[i], dt, qpos[i], qpos[i + 1])
    qvel[0], qvel[-1] = fwd[0], fwd[-1]
    qvel[1:-1] = 0.5 * (fwd[:-1] + fwd[1:])
    return qvel


class RetargetError(ConfigError):
    """A retarget that would leave target joints without motion (it names them)."""


def retarget(motion: Motion, target: Skeleton, joint_map: dict[str, str] | None = None) -> Motion:
    """Play ``motion`` on ``target``, mapping every target DoF or raising :class:`RetargetError`.

    ``joint_map`` (target joint -> source joint) defaults to :func:`~anima.humanoid.joint_map.joint_map_between`.
    Three cases:

    - the same skeleton: the clip unchanged (exact);
    - the target is a reduction of the source's own rig (every hinged target joint is a source joint of
      that name with the same hinge axes and rest frame, as ``cmu08`` is of any clip read with 08.asf):
      angles are copied by name, which is the exact joint-by-joint rotation; a source joint the target
      drops or locks drops its rotation, as the thesis humanoid does;
    - anything else: by rotations. Every target bone (a joint to its next mapped joint, or to its bone end)
      is pointed along the source's matching bone, in world space, by solving for the root orientation and
      all hinge angles in the target's own axes (:func:`anima.humanoid.solve.solve_directions`); rest
      poses and hinge layouts may differ freely. A hinged leaf whose source bone has no end point (no End
      Site, no child) takes the source joint's rotation relative to its parent, in rest frames aligned by
      the torso. A hinged target joint that no mapped bone depends on raises, naming it.

    The root follows the source's mapped root joint, scaled by the ratio of leg lengths (hip-knee-ankle),
    and the clip is shifted vertically so its lowest joint is as high as the source's, scaled: feet that
    touch the ground in the source touch it on the target (:func:`ground`).
    """
    source = motion.skeleton
    if _same_skeleton(source, target):
        return motion
    target_roles = match_roles(target)
    mapping = joint_map if joint_map is not None else joint_map_between(source, target)[0]
    _check_map(source, target, mapping)
    ratio = _leg_ratio(source, target, mapping, target_roles)
    if _is_reduction(source, target, mapping):
        angles = _copy_angles(motion, target)
        out = replace(motion, skeleton=target, angles=angles, root_pos=motion.root_pos * ratio)
    else:
        out = _retarget_by_rotations(motion, target, mapping, target_roles, ratio)
    lowest_source = motion.global_positions()[..., 2].min()
    return ground(out, clearance=lowest_source * ratio)


def _same_skeleton(a: Skeleton, b: Skeleton) -> bool:
    return a.names == b.names and all(
        ja.parent == jb.parent and ja.dof_axes == jb.dof_axes and np.allclose(ja.offset, jb.offset)
        and np.allclose(ja.rest_quat, jb.rest_quat) for ja, jb in zip(a.joints, b.joints, strict=True))


def _check_map(source: Skeleton, target: Skeleton, mapping: dict[str, str]) -> None:
    unknown_t = sorted(set(mapping) - set(target.names))
    unknown_s = sorted(set(mapping.values()) - set(source.names))
    if unknown_t or unknown_s:
        raise RetargetError(f"joint map names joints that do not exist: target {unknown_t}, source {unknown_s}")
    twice = sorted({s for s in mapping.values() if list(mapping.values()).count(s) > 1})
    if twice:
        raise RetargetError(f"joint map uses source joints {twice} for more than one target joint")
    if target.names[0] not in mapping:
        raise RetargetError(f"cannot map target joints [{target.names[0]!r}]: the root has no source joint; "
                            "pass a joint map file")


def _rest_world(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions [J, 3] and frames [J, 4] at zero pose with the root at rest."""
    zero = Motion(skeleton, 1.0, np.zeros((1, 3)), skeleton.joints[0].rest_quat[None],
                  np.zeros((1, skeleton.num_dofs)))
    pos, rot = zero.global_transforms()
    return pos[0], rot[0]


def _chain_length(skeleton: Skeleton, joints: list[str]) -> float:
    pos = _rest_world(skeleton)[0]
    idx = [skeleton.index(j) for j in joints]
    return float(sum(np.linalg.norm(pos[b] - pos[a]) for a, b in itertools.pairwise(idx)))


def _leg_ratio(source: Skeleton, target: Skeleton, mapping: dict[str, str], roles) -> float:
    """Target leg length over source leg length (hip -> knee -> ankle), on the longer side."""
    ratios = []
    for side in ("l", "r"):
        chain = [roles.roles.get(f"{side}_{p}") for p in ("hip", "knee", "ankle")]
        if all(j in mapping for j in chain):
            src = _chain_length(source, [mapping[j] for j in chain])
            if src > 0:
                ratios.append((_chain_length(target, chain), src))
    if ratios:
        tgt, src = max(ratios)
        return tgt / src
    src_leg = source.leg_length()  # no leg in the map: longest chain to a foot-named joint
    return target.leg_length() / src_leg if src_leg > 0 else 1.0


def _is_reduction(source: Skeleton, target: Skeleton, mapping: dict[str, str]) -> bool:
    src_rot, dst_rot = _rest_world(source)[1], _rest_world(target)[1]
    for i, joint in enumerate(target.joints):
        if i and not joint.dof_axes:
            continue
        if mapping.get(joint.name) != joint.name:
            return False
        k = source.index(joint.name)
        turn = quat_angle(quat_mul(quat_conj(src_rot[k]), dst_rot[i]))
        if source.joints[k].dof_axes != joint.dof_axes or turn > 1e-6:
            return False
    return True


def _copy_angles(motion: Motion, target: Skeleton) -> np.ndarray:
    src_index = {n: i for i, n in enumerate(motion.skeleton.dof_names)}
    return motion.angles[:, [src_index[n] for n in target.dof_names]]


def _retarget_by_rotations(motion: Motion, target: Skeleton, mapping: dict[str, str], target_roles: RoleMatch,
                           ratio: float) -> Motion:
    source = motion.skeleton
    src_pos, src_rot = motion.global_transforms()
    src_of = {target.index(t): source.index(s) for t, s in mapping.items()}
    segments = _segments(source, target, src_of, src_pos, src_rot)
    seen = _hinged_joints_seen(target, segments)
    hinged = [i for i, j in enumerate(target.joints) if j.dof_axes]
    leaves = [i for i in hinged if i not in seen and i in src_of and source.joints[src_of[i]].parent >= 0]
    missing = [target.names[i] for i in hinged if i not in seen and i not in leaves]
    if missing:
        raise RetargetError(f"cannot map target joints {missing}: no mapped source bone moves them "
                            f"(map: {mapping}); pass a joint map file")
    initial = _initial_root(target, segments, src_rot[:, src_of[0]])
    root_quat, angles = solve_directions(target, segments, initial)
    if leaves:
        _leaf_rotations(motion, target, src_of, src_rot, leaves, target_roles, angles)
    root_pos = src_pos[:, src_of[0]] * ratio
    return Motion(target, motion.fps, root_pos, root_quat, angles, name=motion.name, cyclic=motion.cyclic,
                  source=motion.source)


def _next_mapped(target: Skeleton, i: int, src_of: dict[int, int]) -> list[int]:
    """The nearest mapped joints below joint ``i``, one per branch."""
    out, stack = [], target.children(i)
    while stack:
        k = stack.pop()
        if k in src_of:
            out.append(k)
        else:
            stack.extend(target.children(k))
    return sorted(out)


def _unit(v: np.ndarray) -> np.ndarray | None:
    """Unit vectors [T, 3], or None when the vector vanishes on some frame (no direction to follow)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return None if np.any(n < 1e-6) else v / n


def _rigid(target: Skeleton, start: int, stop: int) -> bool:
    """True when no hinge turns joint ``stop`` relative to joint ``start``'s parent (a fixed piece of bone)."""
    j = target.joints[stop].parent
    while j >= start:
        if target.joints[j].dof_axes:
            return False
        if j == start:
            return True
        j = target.joints[j].parent
    return True


def _segments(source: Skeleton, target: Skeleton, src_of: dict[int, int], src_pos: np.ndarray,
              src_rot: np.ndarray) -> list[Segment]:
    """Every target bone with a source counterpart: mapped joint -> next mapped joint, else -> bone end.

    Fixed pieces of one body (the pelvis's root -> hip vectors) differ between rigs by their build, not by
    the motion, so where a body carries two or more of them the segments join their far ends instead
    (hip to hip): that axis means the same on every rig.
    """
    rest = _rest_world(target)[0]
    out = []

    def add(a: int, b: int) -> None:
        direction = _unit(src_pos[:, src_of[b]] - src_pos[:, src_of[a]])
        if direction is not None and np.linalg.norm(rest[b] - rest[a]) > 1e-6:
            out.append(Segment(a, b, direction))

    for i, s in sorted(src_of.items()):
        stops = _next_mapped(target, i, src_of)
        rigid = [c for c in stops if _rigid(target, i, c)]
        joined = [(a, b) for a, b in itertools.combinations(rigid, 2) if np.linalg.norm(rest[b] - rest[a]) > 1e-6]
        for a, b in joined:
            add(a, b)
        for c in stops:
            if not any(c in pair for pair in joined):
                add(i, c)
        if not stops and np.linalg.norm(target.joints[i].bone_end) > 1e-6:
            direction = _unit(quat_rotate(src_rot[:, s], source.joints[s].bone_end))
            if direction is not None:
                out.append(Segment(i, END, direction))
    return out


def _hinged_joints_seen(target: Skeleton, segments: list[Segment]) -> set[int]:
    """Joints whose hinges move at least one segment (the joint or an ancestor of its far end, not of both)."""
    def chain(j: int) -> set[int]:
        out = set()
        while j >= 0:
            out.add(j)
            j = target.joints[j].parent
        return out

    seen: set[int] = set()
    for seg in segments:
        far = seg.start if seg.stop == END else target.joints[seg.stop].parent
        seen |= chain(far) - (chain(seg.start) - {seg.start})
    return {j for j in seen if target.joints[j].dof_axes}


def _initial_root(target: Skeleton, segments: list[Segment], fallback: np.ndarray) -> np.ndarray:
    """The root orientation that best points the segments starting at or on the root body (Kabsch, with
    their rest-pose vectors), if they span a plane; the solver refines it."""
    root_frame = replace(target.joints[0], rest_quat=np.array([1.0, 0.0, 0.0, 0.0]))
    rest = _rest_world(Skeleton((root_frame, *target.joints[1:]), target.name))[0]
    own = [s for s in segments if s.stop != END and (s.start == 0 or _rigid(target, 0, s.start))]
    if len(own) < 2:
        return fallback
    local = np.stack([rest[s.stop] - rest[s.start] for s in own])
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    if np.linalg.matrix_rank(local, tol=1e-3) < 2:
        return fallback
    return kabsch(local, np.stack([s.direction for s in own], axis=1))


TORSO_ROLES = ("pelvis", "spine", "spine1", "chest", "neck", "neck1", "head", "l_hip", "r_hip", "l_clavicle",
               "r_clavicle", "l_shoulder", "r_shoulder")


def _rest_alignment(source: Skeleton, target: Skeleton, src_of: dict[int, int], roles: RoleMatch) -> np.ndarray:
    """The rotation taking the source's rest pose onto the target's, fitted on torso joints (limbs may rest
    differently: arms down vs a T-pose), or on every mapped joint when the torso is too sparse."""
    src_rest, dst_rest = _rest_world(source)[0], _rest_world(target)[0]
    torso = {target.index(roles.roles[r]) for r in TORSO_ROLES if r in roles.roles}
    joints = [i for i in src_of if i in torso and i] or [i for i in src_of if i]
    local = np.stack([src_rest[src_of[i]] - src_rest[src_of[0]] for i in joints])
    world = np.stack([dst_rest[i] - dst_rest[0] for i in joints])
    return kabsch(local, world[None])[0]


def _leaf_rotations(motion: Motion, target: Skeleton, src_of: dict[int, int], src_rot: np.ndarray,
                    leaves: list[int], roles: RoleMatch, angles: np.ndarray) -> None:
    """Fill in ``angles`` of hinged leaves: the source joint's rotation relative to its parent, expressed in
    the target joint's rest frame (rest frames aligned by :func:`_rest_alignment`)."""
    source = motion.skeleton
    align = _rest_alignment(source, target, src_of, roles)
    src_rest, dst_rest = _rest_world(source)[1], _rest_world(target)[1]
    for i in leaves:
        s = src_of[i]
        sp = source.joints[s].parent
        frame_s, frame_p = quat_mul(align, src_rest[s]), quat_mul(align, src_rest[sp])
        # relative turn of the source joint in aligned rest-world coordinates
        turn = quat_mul(quat_mul(frame_p, quat_mul(quat_conj(src_rot[:, sp]), src_rot[:, s])), quat_conj(frame_s))
        local = quat_mul(quat_mul(quat_conj(dst_rest[i]), turn), dst_rest[i])
        axes = target.joints[i].dof_axes
        decomposed = quat_to_euler(local, axes) if len(axes) == 3 else project_to_axes(local, axes)
        angles[:, target.dof_slices[i]] = np.unwrap(decomposed, axis=0)


def bone_direction_cosines(source: Motion, result: Motion, joint_map: dict[str, str]) -> dict[str, float]:
    """Mean cosine, over frames, between each mapped bone's world direction in ``result`` and in ``source``.

    A bone runs from a mapped target joint to its next mapped joint (``"lfemur->ltibia"``); fixed pieces
    of one body (the root -> hip vectors, set by each rig's build) are left out. 1.0 is perfect.
    """
    src_pos, dst_pos = source.global_positions(), result.global_positions()
    target = result.skeleton
    src_of = {target.index(t): source.skeleton.index(s) for t, s in joint_map.items()}
    out = {}
    for i in sorted(src_of):
        for c in _next_mapped(target, i, src_of):
            a = _unit(dst_pos[:, c] - dst_pos[:, i])
            b = _unit(src_pos[:, src_of[c]] - src_pos[:, src_of[i]])
            if a is not None and b is not None and not _rigid(target, i, c):
                out[f"{target.names[i]}->{target.names[c]}"] = float(np.mean(np.sum(a * b, axis=-1)))
    return out


def ground(motion: Motion, clearance: float = 0.0) -> Motion:
    """Shift the root height so the lowest joint over the whole clip sits ``clearance`` above z = 0."""
    lowest = motion.global_positions()[..., 2].min()
    shift = np.array([0.0, 0.0, clearance - lowest])
    return replace(motion, root_pos=motion.root_pos + shift)
