"""``anima perceive eval``: KinPose on HumanEva-I ``Validate`` (or the validation carve), clean or noisy input.

Every (take, camera) is one sequence: the keypoints (clean, or corrupted with :class:`CorruptionConfig`'s
fixed seed, keyed by the sequence name) go through the recovered camera of that subject and camera, and the
world joints are scored against the ground truth with :mod:`anima.metrics.pose`. Foot points are the
ankles lowered by the **sole offset**: the 5th percentile of the ground-truth ankle heights over all
``Train`` frames (:func:`sole_offset_m`; a property of the training data, never of the test data, saved
with the model at training time).

Averages: each metric is the mean over sequences weighted by the frames it is defined on (frames for MPJPE,
PA-MPJPE and GP; frame pairs for FS; frame triples for Accel). Tables: the protocol's actions (Walk, Jog,
Box) together (the top-level numbers) and one by one, every action, and all actions together. The ground
truth's own FS and GP are reported beside (``gt_fs``, ``gt_gp``): the floor of these joint-based measures.

``fps`` is the real-time rate of the causal model on one core: frames per second of process CPU time
(one torch thread) when each frame is lifted as it arrives (one forward pass over the last ``RF`` frames)
and its root placed, over :data:`FPS_FRAMES` frames. CPU time, not wall time, so that a machine shared
with other jobs does not distort it.
"""

from __future__ import annotations

import time
from collections import defaultdict
from typing import Any

import numpy as np
import torch

from anima.metrics import pose
from anima.perceive.cameras import Camera
from anima.perceive.corruption import CorruptionConfig, clean, corrupt, keyed_rng
from anima.perceive.humaneva import ANKLES, FPS, NUM_CAMERAS, TABLE_ACTIONS, Take
from anima.perceive.lifter import CausalLifter, estimate_world, input_features, pad_causal, place_root
from anima.perceive.train import camera_of

SOLE_PERCENTILE = 5.0
FPS_FRAMES = 300
METRICS = ("mpjpe", "pa_mpjpe", "accel", "fs", "gp", "gt_fs", "gt_gp")


def sole_offset_m(train_takes: list[Take]) -> float:
    """The ankle height above the sole (m): the ``SOLE_PERCENTILE`` percentile of the GT ankle heights."""
    heights = np.concatenate([t.joints[:, list(ANKLES), 2].ravel() for t in train_takes])
    return float(np.percentile(heights, SOLE_PERCENTILE))


def input_keypoints(take: Take, camera_index: int, variant: str) -> tuple[np.ndarray, np.ndarray]:
    """(keypoints, confidence) of one (take, camera): ``clean`` or ``noisy`` (seeded by the sequence name)."""
    kp = take.keypoints[camera_index]
    if variant == "clean":
        return clean(kp)
    if variant == "noisy":
        cfg = CorruptionConfig()
        return corrupt(kp, FPS, keyed_rng(cfg.seed, f"{take.key}/C{camera_index + 1}"), cfg)
    raise ValueError(f"unknown input {variant!r}; valid: clean, noisy")


def sequence_metrics(pred: np.ndarray, gt: np.ndarray, sole_m: float) -> dict[str, tuple[float, int]]:
    """Each metric of one sequence with the number of items it averages over (module docstring)."""
    t = len(gt)
    feet_pred = pose.foot_points(pred, ANKLES, sole_m)
    feet_gt = pose.foot_points(gt, ANKLES, sole_m)
    out = {"mpjpe": (pose.mpjpe_mm(pred, gt), t), "pa_mpjpe": (pose.pa_mpjpe_mm(pred, gt), t),
           "fs": (pose.foot_sliding_mm(feet_pred), t - 1), "gp": (pose.ground_penetration_mm(feet_pred), t),
           "gt_fs": (pose.foot_sliding_mm(feet_gt), t - 1), "gt_gp": (pose.ground_penetration_mm(feet_gt), t)}
    out["accel"] = (pose.accel_error_mm(pred, gt), t - 2) if t >= 3 else (0.0, 0)
    return out


def _mean(rows: list[dict[str, tuple[float, int]]]) -> dict[str, float]:
    out = {}
    for m in METRICS:
        weight = sum(r[m][1] for r in rows)
        out[m] = float(sum(r[m][0] * r[m][1] for r in rows) / weight) if weight else float("nan")
    return out


def streaming_fps(model: CausalLifter, keypoints: np.ndarray, confidence: np.ndarray, camera: Camera) -> float:
    """Frames per CPU second when each of the first ``FPS_FRAMES`` frames is lifted and placed as it arrives."""
    keypoints, confidence = keypoints[:FPS_FRAMES], confidence[:FPS_FRAMES]
    rf = model.arch.receptive_field
    model.eval()
    start = time.process_time()
    with torch.no_grad():
        features = input_features(keypoints, confidence, camera)
        padded = pad_causal(features, rf)
        for i in range(len(keypoints)):
            rel = model(torch.from_numpy(padded[i : i + rf])[None])[0].double().numpy()
            root = place_root(rel, camera.normalized(keypoints[i : i + 1]), confidence[i : i + 1])
            camera.to_world(rel + root[:, None])
    return len(keypoints) / (time.process_time() - start)


def evaluate(model: CausalLifter, takes: list[Take], cameras: dict[str, Camera], variant: str, sole_m: float
             ) -> dict[str, Any]:
    """The JSON object of ``perceive eval`` (module docstring) for ``takes`` with ``variant`` input."""
    by_action: dict[str, list] = defaultdict(list)
    for take in takes:
        for c in range(NUM_CAMERAS):
            kp, conf = input_keypoints(take, c, variant)
            pred = estimate_world(model, kp, conf, camera_of(cameras, take, c))
            by_action[take.action].append(sequence_metrics(pred, take.joints, sole_m))
    protocol = [r for name in TABLE_ACTIONS.values() for r in by_action.get(name, [])]
    longest = max(takes, key=lambda t: t.num_frames)
    kp, conf = input_keypoints(longest, 0, variant)
    return {**_mean(protocol),
            "fps": streaming_fps(model, kp, conf, camera_of(cameras, longest, 0)),
            "per_action": {short: _mean(by_action[name]) for short, name in TABLE_ACTIONS.items() if name in by_action},
            "every_action": {name: _mean(rows) for name, rows in sorted(by_action.items())},
            "all_actions": _mean([r for rows in by_action.values() for r in rows]),
            "sequences": sum(len(rows) for rows in by_action.values()),
            "frames": NUM_CAMERAS * sum(t.num_frames for t in takes), "sole_offset_m": sole_m}
