"""``--model tracked`` ("KinPose + universal tracker"): the kinematic estimate, tracked by a simulated humanoid.

Per sequence: KinPose's world joints (:func:`anima.perceive.lifter.estimate_world`) are resampled to the
tracker's 30 Hz policy rate, optionally low-passed (:func:`smooth`, its width picked on the validation
carve), turned into a ``cmu08`` motion by inverse kinematics
(:func:`anima.perceive.ik.joints_to_motion`), and followed from the first to the last frame by the shipped
universal tracker (:func:`anima.track.follow.follow_motion`: mean action, 15 PD substeps of a 450 Hz
simulation per frame, implicit residual forces on the root, the humanoid put back onto the reference at
every fall, each such **reset** counted). The output is the simulated humanoid's own 15 HumanEva points
(:class:`anima.perceive.ik.HumanEvaIK`'s joint map on the simulated qpos), at 30 Hz.

This is SimPoE's physics stage *without* its kinematic refinement unit (no keypoint evidence reaches the
humanoid: it sees only the kinematic estimate) and *without* meta-PD (fixed PD gains), with a tracker trained
on CMU mocap, not on estimates. It is not SimPoE. Nor is it causal: the tracker's observation holds the
reference 1, 2, 4, 8 and 15 policy steps ahead, so it runs with a fixed lag of 15 frames (0.5 s).

**Foot points** (FS and GP) are on the humanoid's foot geoms: each foot is a capsule (radius 4 cm); its two
end spheres' lowest points (heel and toe: the capsule's axis ends lowered by the radius, in world z) are the
foot points, 4 per frame, of the simulated (``tracked``) or kinematic (``reference``) qpos.

**Refinement** (``refiner``, ``--refine``): SimPoE's kinematic refinement unit
(:mod:`anima.perceive.refine`, pretrained by :mod:`anima.perceive.refine_train`) moves each frame's IK pose
towards its keypoints before grounding; the tracker then follows the refined motion. The unit reads one frame
at a time (causal); the look-ahead stays the smoothing's and the tracker's. Two more rows: ``refined`` (the
refined pose, kinematic, not simulated) and ``refined_bones`` (the same with the estimate's bone lengths).

**Bone lengths**: by default the humanoid has ``cmu08``'s proportions, not the subject's, which costs MPJPE on
its own (the ``reference`` row of the evaluation measures how much). ``body`` (``--body uniform|segments``)
fits the humanoid to each sequence's estimate instead (:mod:`anima.perceive.body`, :func:`fit_body`): the IK,
the refinement's forward kinematics, the simulated humanoid and its foot points all use the fitted body, and
the tracker (trained on ``cmu08``) follows it; its observations are body-relative.
:func:`with_bone_lengths` gives the humanoid's bone directions the estimate's own bone lengths (per bone, the
median over the sequence of KinPose's), a sequence-level (offline) post-processing reported as its own row.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np

from anima.motion.rotations import quat_to_matrix
from anima.perceive.config import BODY_LIMIT
from anima.perceive.humaneva import PARENTS
from anima.perceive.ik import HumanEvaIK, pose_to_motion, set_bone_lengths
from anima.perceive.run import resample

TRACKER = "tracker"
FOOT_BODIES = ("lfoot", "rfoot")
SMOOTHING_TRUNCATE = 4.0  # the Gaussian reaches this many sigmas into the future
MAX_SMOOTHING_S = 0.125
"""The largest smoothing sigma whose window (4 sigma ahead) stays within the tracker's own 0.5 s lag."""


def smooth(joints: np.ndarray, sigma_s: float, fps: float) -> np.ndarray:
    """``joints [T, 15, 3]`` low-passed in time by a Gaussian of ``sigma_s`` seconds (``0``: unchanged),
    truncated at :data:`SMOOTHING_TRUNCATE` sigmas, edges repeated: a look-ahead of at most
    ``4 sigma`` (0.5 s at :data:`MAX_SMOOTHING_S`), which the tracker's 0.5 s lag already covers."""
    if sigma_s <= 0:
        return joints
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(joints, sigma_s * fps, axis=0, mode="nearest", truncate=SMOOTHING_TRUNCATE)


@dataclasses.dataclass
class Tracker:
    """The universal tracker with what the pipeline needs around it (built once, reused per sequence)."""

    env_cfg: object  # anima.sim.imitation.ImitationConfig
    policy: object  # anima.rl.GaussianMLPPolicy
    ik: HumanEvaIK
    model: mujoco.MjModel  # the humanoid alone, for its foot geoms
    residual: bool = True
    angle_residuals: bool = True
    smoothing_s: float = 0.0
    refiner: object | None = None  # anima.perceive.refine.RefinementUnit: --refine
    evidence_smoothing_s: float = 0.0  # the keypoints' smoothing before the refinement (refine.smooth_evidence)
    body: str = "cmu08"  # anima.perceive.body.BODIES: the humanoid as trained, or fitted per sequence
    body_limit: float = BODY_LIMIT  # the fitted body's factors lie in [1 / limit, limit] (anima.perceive.body)
    fitted: bool = False  # fit_body has made this tracker's humanoid for one sequence

    @property
    def fps(self) -> float:
        return float(self.env_cfg.policy_hz)


def load_tracked(run: str = TRACKER, residual: bool = True, angle_residuals: bool = True,
                 smoothing_s: float = 0.0, refiner: object | None = None, evidence_smoothing_s: float = 0.0,
                 body: str = "cmu08", body_limit: float = BODY_LIMIT) -> Tracker:
    """The tracker ``run`` (a shipped name, run folder or checkpoint) on its ``cmu08`` humanoid.
    ``residual=False``: no residual forces; ``angle_residuals=False``: PD straight to the reference;
    ``smoothing_s``: the estimate's smoothing (:func:`smooth`); ``refiner``: a refinement unit (module
    docstring) and ``evidence_smoothing_s`` the smoothing of the keypoints it reads; ``body``: the humanoid
    (:data:`anima.perceive.body.BODIES`, :func:`fit_body`) and ``body_limit`` its factors' limit."""
    from anima.perceive.body import BODIES

    if body not in BODIES:
        raise ValueError(f"unknown body {body!r}; bodies: {BODIES}")
    for name, sigma in (("smoothing_s", smoothing_s), ("evidence_smoothing_s", evidence_smoothing_s)):
        if not 0.0 <= sigma <= MAX_SMOOTHING_S:
            raise ValueError(f"{name} must lie in [0, {MAX_SMOOTHING_S}] s, got {sigma}")
    from anima.humanoid import HumanoidConfig, build_humanoid, load_preset
    from anima.track.runs import load_tracker

    cfg, policy, _ = load_tracker(run)
    env_cfg = cfg.env_config()
    skeleton = load_preset(env_cfg.humanoid)
    model = build_humanoid(skeleton, HumanoidConfig(actuators=False)).model
    return Tracker(env_cfg, policy, HumanEvaIK(skeleton), model, residual, angle_residuals, smoothing_s, refiner,
                   evidence_smoothing_s, body, body_limit)


def fit_body(tracker: Tracker, estimate: np.ndarray) -> Tracker:
    """The tracker with its humanoid fitted (``tracker.body``, :func:`anima.perceive.body.fitted_skeleton`) to
    the world joints ``estimate [T, 15, 3]`` of one sequence: the IK, the foot model, the refinement's forward
    kinematics and the simulation's humanoid (the env builds the humanoid of the motion's own skeleton,
    ``humanoid: auto``). Unchanged for ``cmu08`` or a tracker already fitted."""
    if tracker.body == "cmu08" or tracker.fitted:
        return tracker
    from anima.humanoid import AUTO, HumanoidConfig, build_humanoid, load_preset
    from anima.perceive.body import fitted_skeleton
    from anima.perceive.ik import HUMANOID

    skeleton = fitted_skeleton(load_preset(HUMANOID), estimate, tracker.body, tracker.body_limit)
    refiner = None if tracker.refiner is None else tracker.refiner.on_skeleton(skeleton)
    model = build_humanoid(skeleton, HumanoidConfig(actuators=False)).model
    return dataclasses.replace(tracker, env_cfg=dataclasses.replace(tracker.env_cfg, humanoid=AUTO),
                               ik=HumanEvaIK(skeleton), model=model, refiner=refiner, fitted=True)


@dataclasses.dataclass
class TrackedSequence:
    """One tracked sequence, all at the tracker's rate (30 Hz)."""

    kinematic: np.ndarray  # [T, 15, 3] KinPose's world joints, resampled
    smoothed: np.ndarray  # [T, 15, 3] the same smoothed: what the IK is given
    sim_joints: np.ndarray  # [T, 15, 3] the simulated humanoid's HumanEva points
    ref_joints: np.ndarray  # [T, 15, 3] the IK reference's points (before any refinement)
    sim_feet: np.ndarray  # [T, 4, 3] foot points of the simulated humanoid
    ref_feet: np.ndarray  # [T, 4, 3] foot points of the reference
    sim_qpos: np.ndarray  # [T, nq]
    resets: list[int]
    residual_force_n: float
    ik_cpu_s: float
    follow_cpu_s: float
    refined_joints: np.ndarray | None = None  # [T, 15, 3] the refined reference (what the tracker followed)
    refined_feet: np.ndarray | None = None  # [T, 4, 3]
    refine_cpu_s: float = 0.0

    @property
    def num_frames(self) -> int:
        return len(self.sim_joints)


def qpos_points(ik: HumanEvaIK, qpos: np.ndarray) -> np.ndarray:
    """The 15 HumanEva points ``[T, 15, 3]`` of ``cmu08`` qpos ``[T, nq]`` (free root, then the hinges)."""
    return ik.points_at(qpos[:, :3], quat_to_matrix(qpos[:, 3:7]), qpos[:, 7:])


def foot_points(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Heel and toe of both foot capsules ``[T, 4, 3]`` (module docstring) for qpos ``[T, nq]``."""
    geoms = [model.body(b).geomadr[0] for b in FOOT_BODIES]
    data = mujoco.MjData(model)
    out = np.zeros((len(qpos), 2 * len(geoms), 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for k, g in enumerate(geoms):
            radius, half = model.geom_size[g, :2]
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            for s, sign in enumerate((-1.0, 1.0)):
                out[t, 2 * k + s] = data.geom_xpos[g] + sign * half * axis - np.array([0.0, 0.0, radius])
    return out


def smoothed_estimate(joints: np.ndarray, fps: float, rate: float, smoothing_s: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(the world joints ``[T, 15, 3]`` at ``fps`` resampled to ``rate``, the same smoothed: :func:`smooth`)."""
    kinematic, _ = resample(np.asarray(joints, np.float64), fps, rate)
    return kinematic, smooth(kinematic, smoothing_s, rate)


def reference_pose(ik: HumanEvaIK, joints: np.ndarray, fps: float, rate: float, smoothing_s: float
                   ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(:func:`smoothed_estimate`'s two, the IK pose of the smoothed joints: root positions, root rotations,
    angles; not grounded)."""
    kinematic, smoothed = smoothed_estimate(joints, fps, rate, smoothing_s)
    return kinematic, smoothed, ik.solve(smoothed)


def track(tracker: Tracker, joints: np.ndarray, fps: float, name: str = "estimate", evidence=None) -> TrackedSequence:
    """Follow the world joints ``[T, 15, 3]`` at ``fps`` with the tracker (module docstring; its humanoid fitted
    to them first, :func:`fit_body`); with a refiner,
    ``evidence`` (:func:`anima.perceive.refine.evidence_of` at the tracker's rate) is the keypoints it reads.
    A sequence of a single frame at the tracker's rate has no step to simulate: the humanoid stands on the
    reference."""
    from anima.humanoid import motion_to_qpos
    from anima.perceive.refine import refine_sequence, smooth_evidence
    from anima.track.follow import follow_motion

    start = time.process_time()
    kinematic, smoothed = smoothed_estimate(joints, fps, tracker.fps, tracker.smoothing_s)
    tracker = fit_body(tracker, kinematic)
    root_pos, root_rot, angles = tracker.ik.solve(smoothed)
    motion = pose_to_motion(tracker.ik.skeleton, tracker.fps, root_pos, root_rot, angles, name=name)
    ik_s = time.process_time() - start
    unrefined, refine_s = None, 0.0
    if tracker.refiner is not None:
        if evidence is None:
            raise ValueError("a tracker with a refinement unit needs the keypoints (evidence) of the sequence")
        start = time.process_time()
        evidence = smooth_evidence(evidence, tracker.evidence_smoothing_s, tracker.fps)
        refined_pos, refined = refine_sequence(tracker.refiner, root_pos, root_rot, angles, evidence,
                                               tracker.ik.limits)
        unrefined = motion
        motion = pose_to_motion(tracker.ik.skeleton, tracker.fps, refined_pos, root_rot, refined, name=name)
        refine_s = time.process_time() - start
    start = time.process_time()
    if motion.num_frames < 2:
        sim_qpos = ref_qpos = motion_to_qpos(motion)
        resets, force = [], 0.0
    else:
        followed = follow_motion(tracker.policy, tracker.env_cfg, motion, residual=tracker.residual,
                                 angle_residuals=tracker.angle_residuals)
        sim_qpos, ref_qpos = followed.sim_qpos, followed.ref_qpos
        resets, force = followed.resets, followed.residual_force_n
    follow_s = time.process_time() - start
    refined_joints = refined_feet = None
    if unrefined is not None:  # ref_qpos is the refined motion: the unrefined reference is the IK's
        refined_joints, refined_feet = qpos_points(tracker.ik, ref_qpos), foot_points(tracker.model, ref_qpos)
        ref_qpos = motion_to_qpos(unrefined)
    return TrackedSequence(kinematic, smoothed, qpos_points(tracker.ik, sim_qpos), qpos_points(tracker.ik, ref_qpos),
                           foot_points(tracker.model, sim_qpos), foot_points(tracker.model, ref_qpos), sim_qpos,
                           resets, force, ik_s, follow_s, refined_joints, refined_feet, refine_s)


def with_bone_lengths(joints: np.ndarray, estimate: np.ndarray) -> np.ndarray:
    """``joints [T, 15, 3]`` with each bone as long as the median over the sequence of that bone in
    ``estimate [T', 15, 3]`` (directions and the pelvis kept)."""
    lengths = np.array([np.median(np.linalg.norm(estimate[:, j] - estimate[:, p], axis=-1)) if p >= 0 else 0.0
                        for j, p in enumerate(PARENTS)])
    return set_bone_lengths(joints, lengths)


ROWS = ("tracked", "tracked_bones", "refined", "refined_bones", "reference", "smoothed", "kinematic")
"""The rows of the tracked evaluation (all at 30 Hz, :func:`sequence_rows`; the ``refined`` ones with a refiner)."""


def grounded_soles(feet: np.ndarray) -> np.ndarray:
    """Foot points shifted in height so that the 5th percentile of each frame's lowest one is at ``z = 0``.
    The tracker's environment grounds a reference on its lowest *joint* (the ankle), which leaves the
    reference's foot capsules 4 cm under the floor; the kinematic reference's FS and GP are measured after
    this shift, as if it stood on its soles."""
    from anima.perceive.ik import FLOOR_PERCENTILE

    out = feet.copy()
    out[..., 2] -= np.percentile(feet[..., 2].min(axis=1), FLOOR_PERCENTILE)
    return out


def _row(pred: np.ndarray, feet: np.ndarray, gt: np.ndarray, gt_feet: np.ndarray) -> dict[str, tuple[float, int]]:
    from anima.metrics import pose

    t = len(gt)
    return {"mpjpe": (pose.mpjpe_mm(pred, gt), t), "pa_mpjpe": (pose.pa_mpjpe_mm(pred, gt), t),
            "accel": (pose.accel_error_mm(pred, gt), t - 2) if t >= 3 else (0.0, 0),
            "fs": (pose.foot_sliding_mm(feet), t - 1), "gp": (pose.ground_penetration_mm(feet), t),
            "gt_fs": (pose.foot_sliding_mm(gt_feet), t - 1), "gt_gp": (pose.ground_penetration_mm(gt_feet), t)}


def sequence_rows(seq: TrackedSequence, estimate: np.ndarray, gt: np.ndarray, sole_m: float
                  ) -> dict[str, dict[str, tuple[float, int]]]:
    """Each row's metrics of one sequence, against the ground truth ``gt`` resampled to 30 Hz:
    ``tracked`` (the humanoid), ``tracked_bones`` (the humanoid with the estimate's bone lengths),
    ``refined`` and ``refined_bones`` (the refined reference, not simulated, and with the estimate's bone
    lengths; only for a refined sequence), ``reference`` (the IK of the smoothed estimate, not simulated),
    ``smoothed`` (KinPose smoothed as the tracker's input) and ``kinematic`` (KinPose itself); these two with
    part 1's foot points, the ankles lowered by the sole offset ``sole_m``."""
    from anima.metrics import pose
    from anima.perceive.humaneva import ANKLES

    gt_feet = pose.foot_points(gt, ANKLES, sole_m)
    rows = {"tracked": _row(seq.sim_joints, seq.sim_feet, gt, gt_feet),
            "tracked_bones": _row(with_bone_lengths(seq.sim_joints, estimate), seq.sim_feet, gt, gt_feet)}
    if seq.refined_joints is not None:
        feet = grounded_soles(seq.refined_feet)
        rows["refined"] = _row(seq.refined_joints, feet, gt, gt_feet)
        rows["refined_bones"] = _row(with_bone_lengths(seq.refined_joints, estimate), feet, gt, gt_feet)
    return {**rows, "reference": _row(seq.ref_joints, grounded_soles(seq.ref_feet), gt, gt_feet),
            "smoothed": _row(seq.smoothed, pose.foot_points(seq.smoothed, ANKLES, sole_m), gt, gt_feet),
            "kinematic": _row(seq.kinematic, pose.foot_points(seq.kinematic, ANKLES, sole_m), gt, gt_feet)}


def _tables(rows: dict[str, list[dict]]) -> dict:
    from anima.perceive.evaluate import _mean
    from anima.perceive.humaneva import TABLE_ACTIONS

    protocol = [r for name in TABLE_ACTIONS.values() for r in rows.get(name, [])]
    return {**_mean(protocol),
            "per_action": {short: _mean(rows[name]) for short, name in TABLE_ACTIONS.items() if name in rows},
            "all_actions": _mean([r for action in rows.values() for r in action])}


def evaluate_tracked(kinpose, tracker: Tracker, takes: list, cameras: dict, variant: str, sole_m: float,
                     progress=None) -> dict:
    """The JSON object of ``perceive eval --model tracked``: the ``tracked`` row's metrics at the top (and
    per action), every row of :data:`ROWS` under ``rows``, the resets, the mean residual force, and the
    speed: ``fps`` = frames per CPU second of the tracker's policy and simulation (one core, one torch
    thread), ``fps_pipeline`` with the lifting, IK and refinement included; with a refiner ``fps_refine``
    (its frames per CPU second, each sequence one batch) and ``fps_refine_streaming`` (one frame per call,
    :func:`anima.perceive.refine.streaming_fps`)."""
    from collections import defaultdict

    from anima.perceive.evaluate import input_keypoints
    from anima.perceive.humaneva import FPS, NUM_CAMERAS
    from anima.perceive.lifter import estimate_world
    from anima.perceive.refine import evidence_of
    from anima.perceive.train import camera_of

    by_row: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    resets = frames = 0
    force = lift_s = ik_s = follow_s = refine_s = 0.0
    for take in takes:
        for c in range(NUM_CAMERAS):
            kp, conf = input_keypoints(take, c, variant)
            camera = camera_of(cameras, take, c)
            start = time.process_time()
            estimate = estimate_world(kinpose, kp, conf, camera)
            lift_s += time.process_time() - start
            seq = track(tracker, estimate, FPS, name=f"{take.key}/C{c + 1}",
                        evidence=evidence_of(kp, conf, camera, FPS, tracker.fps))
            gt, _ = resample(take.joints, FPS, tracker.fps)
            for row, values in sequence_rows(seq, estimate, gt[: seq.num_frames], sole_m).items():
                by_row[row][take.action].append(values)
            resets += len(seq.resets)
            frames += seq.num_frames
            force += seq.residual_force_n * seq.num_frames
            ik_s, follow_s = ik_s + seq.ik_cpu_s, follow_s + seq.follow_cpu_s
            refine_s += seq.refine_cpu_s
            if progress is not None:
                progress(f"{take.key}/C{c + 1}: {seq.num_frames} frames, {len(seq.resets)} resets")
    tables = {row: _tables(by_row[row]) for row in ROWS if row in by_row}
    out = {**tables["tracked"], "rows": tables, "resets": resets, "frames": frames,
           "resets_per_minute": resets / (frames / tracker.fps / 60.0), "residual_force_n": force / frames,
           "fps": frames / follow_s, "fps_pipeline": frames / (follow_s + ik_s + lift_s + refine_s),
           "sequences": NUM_CAMERAS * len(takes), "rate_hz": tracker.fps, "sole_offset_m": sole_m,
           "residual": tracker.residual, "angle_residuals": tracker.angle_residuals,
           "smoothing_s": tracker.smoothing_s, "refine": tracker.refiner is not None,
           "evidence_smoothing_s": tracker.evidence_smoothing_s}
    if tracker.refiner is not None:
        out.update(fps_refine=frames / refine_s, fps_refine_streaming=_streaming_refine_fps(
            kinpose, tracker, max(takes, key=lambda t: t.num_frames), cameras, variant))
    return out


def _streaming_refine_fps(kinpose, tracker: Tracker, take, cameras: dict, variant: str) -> float:
    """:func:`anima.perceive.refine.streaming_fps` on ``take``'s first camera (its IK pose as the pipeline
    makes it)."""
    from anima.perceive.evaluate import input_keypoints
    from anima.perceive.humaneva import FPS
    from anima.perceive.lifter import estimate_world
    from anima.perceive.refine import evidence_of, streaming_fps
    from anima.perceive.train import camera_of

    kp, conf = input_keypoints(take, 0, variant)
    camera = camera_of(cameras, take, 0)
    _, _, pose = reference_pose(tracker.ik, estimate_world(kinpose, kp, conf, camera), FPS, tracker.fps,
                                tracker.smoothing_s)
    return streaming_fps(tracker.refiner, *pose, evidence_of(kp, conf, camera, FPS, tracker.fps), tracker.ik.limits)


INPUT_CAMERA = "input"


def input_camera_scene(tracker: Tracker, camera, size: tuple[int, int]) -> mujoco.MjModel:
    """The humanoid on its stage with a MuJoCo camera named :data:`INPUT_CAMERA` where the input camera is:
    at its centre, MuJoCo's camera axes (x right, y up, looking down -z) from the world-to-camera rotation's
    rows (OpenCV's x right, y down, z forward), the vertical field of view from ``fy`` and the image height
    ``size[1]`` (the principal point is taken at the image centre)."""
    from anima.humanoid import HumanoidConfig, build_spec
    from anima.render import add_stage

    spec = build_spec(tracker.ik.skeleton, HumanoidConfig(actuators=False))
    add_stage(spec)
    fovy = float(np.degrees(2.0 * np.arctan(0.5 * size[1] / camera.K[1, 1])))
    spec.worldbody.add_camera(name=INPUT_CAMERA, pos=camera.center, fovy=fovy,
                              xyaxes=np.concatenate([camera.R[0], -camera.R[1]]))
    return spec.compile()


def humanoid_frames(tracker: Tracker, seq: TrackedSequence, camera, size: tuple[int, int], keypoints=None):
    """RGB frames ``[H, W, 3]`` of the simulated humanoid seen from the input camera, one per tracked frame;
    with ``keypoints`` (``([T, 15, 2] px, [T, 15] confidence)`` at the tracker's rate) the input keypoints
    drawn on top (green)."""
    from PIL import Image, ImageDraw

    from anima.render import Renderer

    model = input_camera_scene(tracker, camera, size)
    data = mujoco.MjData(model)
    renderer = Renderer(model, size[0], size[1], camera=INPUT_CAMERA, shadows=False)
    resets = set(seq.resets)
    try:
        for t, q in enumerate(seq.sim_qpos):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            image = Image.fromarray(renderer.render(data))
            draw = ImageDraw.Draw(image)
            if keypoints is not None:
                for (u, v), c in zip(keypoints[0][t], keypoints[1][t], strict=True):
                    if c > 0:
                        draw.ellipse([u - 3, v - 3, u + 3, v + 3], fill=(40, 170, 60))
            if t in resets:
                draw.rectangle([0, size[1] - 12, size[0] - 1, size[1] - 1], fill=(220, 60, 40))  # a reset
            yield np.asarray(image)
    finally:
        renderer.close()
