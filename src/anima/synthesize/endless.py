"""Endless synthesis, the dual-policy loop: kappa proposes, the tracker follows, from the simulated state on.

Each segment: kappa samples the next ``FUTURE`` frames (2 s) from the last ``PAST + 1`` frames of the
*simulated* motion (:func:`anima.synthesize.kinematic.next_segment`), and the tracker follows the reference
``[current simulated frame, 60 generated frames]`` starting from the current simulated state, position and
velocity (``initial_state``), so the motion is physically continuous across segment seams. The first
segment starts on the start clip's frame (its reference velocity). A fall (or a blown-up simulation) resets
the humanoid onto the reference at that frame (:func:`anima.track.follow.follow_motion`) and counts in
``falls``; the loop goes on from there. The humanoid's history then restarts too: kappa's next past holds
the reference up to the reset and the simulation after it (a fallen body's frames followed by a jump back
onto the reference would be a motion no training clip has; docs/results/synthesize.md measures the rule).

With ``retries > 0`` the loop looks ahead: a proposal the tracker falls on is simulated and thrown away,
and kappa proposes again from the same state, up to ``retries`` times (the last try is kept whatever
happens). The thrown-away tries are counted in ``rejected``; they are not part of the motion. This is a
test-time stand-in for the thesis's tracker fine-tuned on generated segments, not part of its loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch

from anima.humanoid import HumanoidConfig, build_spec, load_preset
from anima.metrics.synthesis import foot_sliding_mm
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import FOOT_PATTERN, ImitationConfig
from anima.synthesize.checkpoints import Predictor
from anima.synthesize.data import FPS, FUTURE, HUMANOID, PAST
from anima.synthesize.kinematic import next_segment
from anima.synthesize.physics import qpos_motion
from anima.track.follow import FollowedMotion, follow_motion


@dataclass
class Synthesis:
    """The simulated motion of an endless-synthesis run and the reference it followed, frame by frame."""

    sim_qpos: np.ndarray  # [T, nq], T = 1 + segments * FUTURE (frame 0: the start state)
    ref_qpos: np.ndarray  # [T, nq] the generated reference
    segments: list[FollowedMotion] = field(default_factory=list)  # segment k covers frames 60k .. 60(k+1)
    fall_frames: list[int] = field(default_factory=list)  # frames at which a fall reset the humanoid
    rejected: int = 0  # proposals simulated and thrown away because the tracker fell on them (retries)

    @property
    def falls(self) -> int:
        return len(self.fall_frames)

    @property
    def sim_minutes(self) -> float:
        return (len(self.sim_qpos) - 1) / FPS / 60.0

    @property
    def residual_force_n(self) -> float:
        """Mean residual force of the segments (each a mean over its 60 steps), N."""
        return float(np.mean([s.residual_force_n for s in self.segments]))

    def continuous(self) -> np.ndarray:
        """``[T - 1]`` bool: whether the step into each frame was simulated (False into a fall's reset)."""
        mask = np.ones(len(self.sim_qpos) - 1, dtype=bool)
        mask[np.asarray(self.fall_frames, dtype=np.int64) - 1] = False
        return mask


def synthesize(predictor: Predictor, policy: GaussianMLPPolicy, env_cfg: ImitationConfig, start_qpos: np.ndarray,
               segments: int, seed: int = 0, retries: int = 0) -> Synthesis:
    """``segments`` chained 2 s segments after ``start_qpos [PAST + 1, 7 + D]`` (a clip's first frames),
    each re-proposed up to ``retries`` times while the tracker falls on it (module docstring).

    kappa's latents come from a generator seeded with ``seed``; the tracker acts with its mean action, so a
    seed fixes the whole run.
    """
    start_qpos = np.asarray(start_qpos, dtype=np.float64)
    if start_qpos.shape[0] != PAST + 1:
        raise ValueError(f"start_qpos must hold {PAST + 1} frames, got {start_qpos.shape[0]}")
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    generator = torch.Generator().manual_seed(seed)
    history = start_qpos  # the past kappa conditions on: the start clip, then what the humanoid lived (_lived)
    sim, ref = [start_qpos[-1:]], [start_qpos[-1:]]
    out = Synthesis(np.zeros(0), np.zeros(0))
    state = None  # (qpos, qvel) to go on from; None: the first segment starts on its reference
    for k in range(segments):
        for attempt in range(retries + 1):
            _, generated = next_segment(predictor, history[-(PAST + 1) :], generator)
            reference = np.concatenate([history[-1:], generated])
            followed = follow_motion(policy, env_cfg, qpos_motion(reference, f"segment {k}"), initial_state=state)
            if not followed.resets or attempt == retries:
                break
            out.rejected += 1
        out.segments.append(followed)
        out.fall_frames += [k * FUTURE + r for r in followed.resets]
        sim.append(followed.sim_qpos[1:])
        ref.append(followed.ref_qpos[1:])
        history = np.concatenate([history, _lived(followed)])[-(PAST + 1) :]
        state = (followed.sim_qpos[-1], followed.final_qvel)
    out.sim_qpos, out.ref_qpos = np.concatenate(sim), np.concatenate(ref)
    return out


def _lived(followed: FollowedMotion) -> np.ndarray:
    """Frames ``1..`` of a followed segment as the humanoid's history: the reference up to its last reset
    (where the humanoid was put back onto it), the simulation from there on."""
    cut = followed.resets[-1] + 1 if followed.resets else 1
    return np.concatenate([followed.ref_qpos[1:cut], followed.sim_qpos[cut:]])


def foot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the capsule geoms on the humanoid's foot bodies (names matching ``foot``, ``ankle``, ``toe``)."""
    ids = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
           and FOOT_PATTERN.search(model.body(model.geom_bodyid[g]).name)]
    if not ids:
        raise ValueError("the model has no capsule geom on a foot body")
    return np.asarray(ids)


def foot_tracks(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame of a cmu08 qpos sequence ``[T, nq]``: the foot geoms' centers ``[T, F, 3]`` and the height
    of each capsule's lowest surface point ``[T, F]`` (center height minus the axis half-extent minus the
    radius) above the floor (z = 0)."""
    model = build_spec(load_preset(HUMANOID), HumanoidConfig(actuators=False)).compile()
    data = mujoco.MjData(model)
    feet = foot_geoms(model)
    radius, half = model.geom_size[feet, 0], model.geom_size[feet, 1]
    centers, lowest = [], []
    for q in np.asarray(qpos, dtype=np.float64):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        axis_z = data.geom_xmat[feet].reshape(-1, 3, 3)[:, 2, 2]  # z component of each capsule's axis
        centers.append(data.geom_xpos[feet].copy())
        lowest.append(data.geom_xpos[feet, 2] - np.abs(axis_z) * half - radius)
    return np.array(centers), np.array(lowest)


def summary(result: Synthesis) -> dict[str, float]:
    """What ``anima synthesize --json`` prints: sim_minutes, segments, falls, foot_sliding_mm, residual_force_n,
    and rejected (proposals thrown away by the lookahead; 0 without ``retries``)."""
    centers, lowest = foot_tracks(result.sim_qpos)
    return {
        "sim_minutes": result.sim_minutes,
        "segments": len(result.segments),
        "falls": result.falls,
        "foot_sliding_mm": foot_sliding_mm(centers[..., :2], lowest, result.continuous()),
        "residual_force_n": result.residual_force_n,
        "rejected": result.rejected,
    }


def clip_qpos(path: str = "") -> np.ndarray:
    """The cmu08 qpos ``[T, 7 + D]`` at 30 Hz of a start clip (any format ``anima`` reads, retargeted and
    cached by :func:`anima.track.library.load_library`); ``""`` is the shipped walk 02_01."""
    from anima.paths import MOCAP_ASSETS
    from anima.track.library import load_library

    clip = load_library([path or str(MOCAP_ASSETS / "02_01.amc")], humanoid=HUMANOID, fps=FPS, strict=True).motions[0]
    return np.concatenate([clip.root_pos, clip.root_quat, clip.angles], axis=1)


def start_frames(qpos: np.ndarray, seed: int) -> np.ndarray:
    """``PAST + 1`` consecutive frames of a clip's qpos ``[T, nq]`` from a start frame drawn with ``seed``."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if len(qpos) < PAST + 1:
        raise ValueError(f"a start clip needs at least {PAST + 1} frames at 30 Hz, got {len(qpos)}")
    first = int(np.random.default_rng(seed).integers(0, len(qpos) - PAST))
    return qpos[first : first + PAST + 1]


def render_synthesis(result: Synthesis, out: str, label: str, camera: str = "track", width: int = 480,
                     height: int = 360, shadows: bool | None = None) -> int:
    """MP4 of the simulated humanoid with its generated reference overlaid (translucent); the camera looks at
    the body and, for ``track``, turns with its travel. The corner shows the segment and the falls so far."""
    from anima.imitate.render import scene_with_ghost
    from anima.render import Renderer, camera_azimuth, caption, write_video

    model, nq = scene_with_ghost(HUMANOID)
    data = mujoco.MjData(model)
    falls = np.searchsorted(np.asarray(result.fall_frames), np.arange(len(result.sim_qpos)), side="right")

    def frames():
        for t in range(len(result.sim_qpos)):
            data.qpos[:nq], data.qpos[nq:] = result.sim_qpos[t], result.ref_qpos[t]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            segment = min(t // FUTURE + 1, len(result.segments))
            yield caption(renderer.render(data), f"{label}  segment {segment}/{len(result.segments)}  "
                                                 f"falls {falls[t]}  {t / FPS:.1f} s")

    renderer = Renderer(model, width, height, azimuth=camera_azimuth(camera, result.sim_qpos[:, :3]), distance=4.5,
                        follow_heading=camera == "track", shadows=shadows)
    try:
        return write_video(out, frames(), FPS)
    finally:
        renderer.close()
