"""Video of a policy: the simulated humanoid beside (or overlaid on) a translucent reference."""

from __future__ import annotations

from pathlib import Path

import mujoco

from anima.humanoid import HumanoidConfig, build_spec, load_preset
from anima.humanoid.presets import humanoid_skeleton
from anima.imitate.config import ImitateConfig, resolve_clip
from anima.imitate.evaluate import Episode
from anima.motion import load_motion
from anima.motion.skeleton import Skeleton
from anima.render import Renderer, add_stage, camera_azimuth, render_frames, write_png, write_video

GHOST_RGBA = (0.35, 0.6, 0.95, 0.35)


def _skeleton(humanoid: str | ImitateConfig) -> Skeleton:
    """A preset's skeleton, or a run config's humanoid (``auto`` resolved for its clip)."""
    if isinstance(humanoid, str):
        return load_preset(humanoid)
    clip = load_motion(resolve_clip(humanoid.clip), skeleton=humanoid.skeleton or None)
    return humanoid_skeleton(humanoid.humanoid, clip)


def scene_with_ghost(humanoid: str | ImitateConfig) -> tuple[mujoco.MjModel, int]:
    """A render-only model: the simulated humanoid (a preset name, or a run config's) plus a translucent
    copy (prefix ``ref_``) for the reference. Returns the model and the simulated humanoid's qpos size."""
    skeleton = _skeleton(humanoid)
    spec = build_spec(skeleton, HumanoidConfig(actuators=False))
    nq = spec.compile().nq
    build_spec(skeleton, HumanoidConfig(actuators=False, rgba=GHOST_RGBA, floor=False), prefix="ref_", spec=spec)
    add_stage(spec)
    return spec.compile(), nq


def render_episode(humanoid: str | ImitateConfig, label: str, episode: Episode, out: str | Path, fps: float = 30.0,
                   width: int = 480, height: int = 360, side_offset: float = 0.0, png: str | Path | None = None,
                   camera: str = "side", shadows: bool | None = None) -> int:
    """Write the episode of the ``humanoid`` (a preset name or a run config) as an MP4 (reference shifted
    ``side_offset`` meters sideways, 0 = overlaid; ``camera``: side, front or track), with ``label`` (the
    clip name) and the frame counter in the corner."""
    model, nq = scene_with_ghost(humanoid)
    data = mujoco.MjData(model)

    def set_state(t: int) -> None:
        data.qpos[:nq] = episode.sim_qpos[t]
        data.qpos[nq:] = episode.ref_qpos[t]
        data.qpos[nq + 1] += side_offset
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)

    renderer = Renderer(model, width, height, azimuth=camera_azimuth(camera, episode.ref_qpos[:, :3]), distance=4.5,
                        follow_heading=camera == "track", shadows=shadows)
    try:
        frames = render_frames(renderer, data, range(len(episode.sim_qpos)), set_state, label=label)
        count = write_video(out, frames, fps)
        if png is not None:
            set_state(len(episode.sim_qpos) // 2)
            write_png(png, renderer.render(data))
    finally:
        renderer.close()
    return count
