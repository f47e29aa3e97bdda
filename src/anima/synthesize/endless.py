"""Endless synthesis, the dual-policy loop: kappa proposes, the tracker follows, from the simulated state on.

Each segment: kappa samples the next ``FUTURE`` frames (2 s) from the last ``PAST + 1`` frames of the
*simulated* motion (:func:`anima.synthesize.kinematic.next_segment`), and the tracker follows the reference
``[current simulated frame, 60 generated frames]`` starting from the current simulated state, position and
velocity (``initial_state``), so the motion is physically continuous across segment seams. The first
segment starts on the start clip's frame (its reference velocity).

A fall (or a blown-up simulation) counts in ``falls`` and is recovered from in one of two ways:

- ``recover_from`` given (the default of ``anima synthesize``, :class:`Recovery`): the segment ends at the
  fall, and the loop restarts from a window of *real mocap* (``PAST + 1`` frames of that clip, which the
  CLI makes the start clip, at a seeded random frame), turned and moved so that its last frame stands where
  the fallen humanoid's root is and faces its heading, and lifted so no geom of it is under the floor. The
  humanoid goes on from that last frame with the mocap's velocity, and kappa's next past is the window: a
  past of its training distribution, from a standing state the tracker was trained to start from. Without
  it the falls cascade (docs/results/synthesize.md): kappa's reference at the fall is often a pose no human
  holds, and a past of a fallen body makes kappa propose more of them.
- ``recover_from=None`` (``--recovery reference``, the thesis's plain loop): the humanoid is reset onto
  kappa's reference at that frame (:func:`anima.track.follow.follow_motion`) and the segment goes on; kappa's
  next past holds the reference up to the reset and the simulation after it.

With ``retries > 0`` the loop looks ahead: a proposal the tracker falls on is simulated and thrown away,
and kappa proposes again from the same state, up to ``retries`` times (the last try is kept whatever
happens). The thrown-away tries are counted in ``rejected``; they are not part of the motion. This is a
test-time stand-in for the thesis's tracker fine-tuned on generated segments, not part of its loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np
import torch

from anima.humanoid import HumanoidConfig, build_spec, load_preset, qpos_to_qvel
from anima.metrics.synthesis import foot_sliding_mm
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import FOOT_PATTERN, ImitationConfig
from anima.synthesize.checkpoints import Predictor
from anima.synthesize.data import FPS, FUTURE, HUMANOID, PAST
from anima.synthesize.features import turned_to, twist_heading
from anima.synthesize.kinematic import next_segment
from anima.synthesize.physics import qpos_motion
from anima.track.follow import FollowedMotion, follow_motion


@dataclass
class Synthesis:
    """The simulated motion of an endless-synthesis run and the reference it followed, frame by frame."""

    sim_qpos: np.ndarray  # [T, nq], T = 1 + segments * FUTURE (frame 0: the start state)
    ref_qpos: np.ndarray  # [T, nq] the generated reference
    segments: list[FollowedMotion] = field(default_factory=list)  # the followed proposals, in order
    segment_starts: list[int] = field(default_factory=list)  # segment k's frame 0 is frame segment_starts[k]
    fall_frames: list[int] = field(default_factory=list)  # frames at which a fall's reset or recovery put it
    rejected: int = 0  # proposals simulated and thrown away because the tracker fell on them (retries)

    @property
    def falls(self) -> int:
        return len(self.fall_frames)

    @property
    def sim_minutes(self) -> float:
        return (len(self.sim_qpos) - 1) / FPS / 60.0

    @property
    def residual_force_n(self) -> float:
        """Mean residual force of the segments (each a mean over its steps, weighted by its frames), N."""
        return float(np.average([s.residual_force_n for s in self.segments],
                                weights=[s.num_frames for s in self.segments]))

    def continuous(self) -> np.ndarray:
        """``[T - 1]`` bool: whether the step into each frame was simulated (False into a fall's reset)."""
        mask = np.ones(len(self.sim_qpos) - 1, dtype=bool)
        mask[np.asarray(self.fall_frames, dtype=np.int64) - 1] = False
        return mask


def synthesize(predictor: Predictor, policy: GaussianMLPPolicy, env_cfg: ImitationConfig, start_qpos: np.ndarray,
               segments: int, seed: int = 0, retries: int = 0,
               recover_from: np.ndarray | None = None) -> Synthesis:
    """``1 + segments * FUTURE`` frames of motion after ``start_qpos [PAST + 1, 7 + D]`` (a clip's frames),
    each proposal re-proposed up to ``retries`` times while the tracker falls on it; after a fall the loop
    restarts from a window of the clip ``recover_from [T, 7 + D]`` (``None``: reset onto the reference;
    module docstring).

    kappa's latents come from a generator seeded with ``seed``, the recovery windows from another one; the
    tracker acts with its mean action, so a seed fixes the whole run.
    """
    start_qpos = np.asarray(start_qpos, dtype=np.float64)
    if start_qpos.shape[0] != PAST + 1:
        raise ValueError(f"start_qpos must hold {PAST + 1} frames, got {start_qpos.shape[0]}")
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    recovery = None if recover_from is None else Recovery(recover_from, seed)
    frames = 1 + segments * FUTURE
    generator = torch.Generator().manual_seed(seed)
    history = start_qpos  # the past kappa conditions on: the start clip, then what the humanoid lived
    sim, ref = [start_qpos[-1:]], [start_qpos[-1:]]
    out = Synthesis(np.zeros(0), np.zeros(0))
    state = None  # (qpos, qvel) to go on from; None: the first segment starts on its reference
    length = 1  # frames so far
    while length < frames:
        for attempt in range(retries + 1):
            _, generated = next_segment(predictor, history[-(PAST + 1) :], generator)
            reference = np.concatenate([history[-1:], generated])
            followed = follow_motion(policy, env_cfg, qpos_motion(reference, f"segment {len(out.segments)}"),
                                     initial_state=state, stop_at_fall=recovery is not None)
            if not followed.resets or attempt == retries:
                break
            out.rejected += 1
        out.segments.append(followed)
        out.segment_starts.append(length - 1)
        out.fall_frames += [length - 1 + r for r in followed.resets]
        sim.append(followed.sim_qpos[1:])
        ref.append(followed.ref_qpos[1:])
        length += followed.num_frames - 1
        if recovery is not None and followed.resets:  # it fell into the frame after these: restart there
            window, qvel = recovery.window(followed.sim_qpos[-1])
            sim.append(window[-1:])
            ref.append(window[-1:])
            length += 1
            history, state = window, (window[-1], qvel)
        else:
            history = np.concatenate([history, _lived(followed)])[-(PAST + 1) :]
            state = (followed.sim_qpos[-1], followed.final_qvel)
    out.sim_qpos, out.ref_qpos = np.concatenate(sim)[:frames], np.concatenate(ref)[:frames]
    out.fall_frames = [f for f in out.fall_frames if f < frames]
    return out


class Recovery:
    """Where the loop restarts after a fall: ``PAST + 1``-frame windows of a real clip ``qpos [T, 7 + D]``
    (30 Hz), drawn with a generator seeded with ``seed``, each turned and moved onto the fallen humanoid's
    root position and heading and lifted clear of the floor."""

    def __init__(self, qpos: np.ndarray, seed: int):
        self.qpos = np.asarray(qpos, dtype=np.float64)
        if len(self.qpos) < PAST + 1:
            raise ValueError(f"a recovery clip needs at least {PAST + 1} frames at 30 Hz, got {len(self.qpos)}")
        self.rng = np.random.default_rng([seed, 1])  # apart from the start frame's generator (start_frames)
        self.model = _floor_model()

    def window(self, fallen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(window ``[PAST + 1, nq]``, the velocity ``[nv]`` at its last frame) placed at ``fallen [nq]``."""
        first = int(self.rng.integers(0, len(self.qpos) - PAST))
        window = turned_to(self.qpos[first : first + PAST + 1], fallen[:2], float(twist_heading(fallen[3:7])))
        window[:, 2] += max(0.0, -floor_clearance(self.model, window[-1]))
        return window, qpos_to_qvel(self.model, window[-2:], FPS)[-1]


@lru_cache(maxsize=1)
def _floor_model() -> mujoco.MjModel:
    """The humanoid on its floor, without actuators (kinematics and floor distances only)."""
    return build_spec(load_preset(HUMANOID), HumanoidConfig(actuators=False)).compile()


def floor_clearance(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Signed distance (m) from the floor to the lowest geom of the humanoid at ``qpos`` (negative: inside)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    return min(mujoco.mj_geomDistance(model, data, g, floor, 10.0, None) for g in range(model.ngeom) if g != floor)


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
    model = _floor_model()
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
            segment = int(np.searchsorted(result.segment_starts, t, side="right"))
            yield caption(renderer.render(data), f"{label}  segment {segment}/{len(result.segments)}  "
                                                 f"falls {falls[t]}  {t / FPS:.1f} s")

    renderer = Renderer(model, width, height, azimuth=camera_azimuth(camera, result.sim_qpos[:, :3]), distance=4.5,
                        follow_heading=camera == "track", shadows=shadows)
    try:
        return write_video(out, frames(), FPS)
    finally:
        renderer.close()
