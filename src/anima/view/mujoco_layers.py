"""MuJoCo models as viewer layers: each geom becomes a mesh, posed per frame from a list of qpos."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import mujoco
import numpy as np
from tqdm import tqdm

from anima.view.viewer import Bodies


def geom_mesh(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of geom ``g`` in its own frame; None for planes (the viewer draws its own ground)."""
    import trimesh

    kind, size = model.geom_type[g], model.geom_size[g]
    types = mujoco.mjtGeom
    if kind == types.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[8, 8])
    elif kind == types.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == types.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size)
    elif kind == types.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=12)
    elif kind == types.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size)
    elif kind == types.mjGEOM_MESH:
        mesh_id = model.geom_dataid[g]
        start, count = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
        face_start, face_count = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
        return (model.mesh_vert[start:start + count].copy(),
                model.mesh_face[face_start:face_start + face_count].copy())
    else:
        return None
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def geom_color(model: mujoco.MjModel, g: int) -> np.ndarray:
    """RGB uint8 of geom ``g`` (its material's colour when it has one)."""
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return (np.clip(rgba[:3], 0, 1) * 255).astype(np.uint8)


def geom_poses(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> np.ndarray:
    """[G, 7] world position and quaternion (w, x, y, z) of ``geoms`` for the current kinematics."""
    quats = np.empty((len(geoms), 4))
    for i, g in enumerate(geoms):
        mujoco.mju_mat2Quat(quats[i], data.geom_xmat[g])
    return np.concatenate([data.geom_xpos[geoms], quats], axis=1)


def body_layers(model: mujoco.MjModel, frames: int, set_state: Callable[[mujoco.MjData, int], None],
                groups: dict[str, tuple[Iterable[int], float]], desc: str = "frames") -> list[Bodies]:
    """One :class:`Bodies` layer per group {name: (geom ids, opacity)}, posed at every frame after
    ``set_state(data, t)`` has set the qpos (kinematics are run here). Shows a progress bar."""
    data = mujoco.MjData(model)
    meshes = {name: {g: mesh for g in geoms if (mesh := geom_mesh(model, g)) is not None}
              for name, (geoms, _) in groups.items()}
    ids = {name: np.array(list(drawn), dtype=int) for name, drawn in meshes.items()}
    poses = {name: np.empty((frames, len(g), 7)) for name, g in ids.items()}
    for t in tqdm(range(frames), desc=desc, unit="frame", leave=False):
        set_state(data, t)
        mujoco.mj_kinematics(model, data)
        for name, g in ids.items():
            poses[name][t] = geom_poses(model, data, g)
    return [Bodies(name, list(meshes[name].values()), np.array([geom_color(model, g) for g in ids[name]]),
                   poses[name], opacity=groups[name][1]) for name in groups]


def geoms_of_bodies(model: mujoco.MjModel, accept: Callable[[str], bool]) -> list[int]:
    """Geoms whose body's name passes ``accept`` (world geoms, such as the floor, never do)."""
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0 and
            accept(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) or "")]
