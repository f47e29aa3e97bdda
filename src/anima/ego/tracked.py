"""Estimation with the humanoid in the loop: PoseReg's per-frame states, followed by the universal tracker.

This is **not** the thesis's estimation policy (ch. 7 trains a policy that reads the video features at every
step, with its own estimation reward). Here the video is read once, by PoseReg (:mod:`anima.ego.posereg`): its
states become a cmu08 reference motion (root path integrated from the estimated heading-frame velocities,
:func:`anima.ego.state.qpos_from_state`), and the shipped universal tracker (:mod:`anima.track`, trained on
mocap only, never on video) follows that reference in physics with its mean action
(:func:`anima.track.follow.follow_motion`). The output is the simulated humanoid's joint angles: simulated
motion between resets, but only as good as PoseReg's reference and the tracker's tracking of it.

Value-based fail-safe (thesis ch. 7, digest §7.1.11, kappa = 0.6): after every step the tracker's critic
scores the new state, and when ``V(s_t) < kappa * V_typical`` the humanoid is reset onto the reference at that
frame (PoseReg's state there, as the thesis resets to F's prediction). ``V_typical`` is fixed before any test
data is seen (:func:`calibrate`): the **median** of ``V(s_t)`` over every step of the tracker following
PoseReg's estimates of the training takes without a fail-safe (resets only at falls). The median, because a
fall's last steps drag a mean down; a fixed training-set value instead of the thesis's running mean of the
test rollout, because a running mean drifts down with the rollout it judges. Falls (the tracker env's own
termination: a body on the ground, a large joint error) reset as well; ``n_reset`` counts both kinds,
``n_failsafe`` the value-triggered ones.

Calibration file (``anima ego failsafe``, JSON, written atomically): ``format`` "anima.ego.failsafe/1",
``typical_value`` (the median), ``kappa``, ``threshold`` (= kappa x median), value quantiles, ``steps``,
``takes``, ``falls``, the ``tracker`` and ``posereg`` fingerprints (sha256 of their weights) and the ``smooth``
and ``max_joint_error`` settings: a calibration made for another tracker, PoseReg or hand-over is refused, since
the value scale is the critic's own and depends on the reference it is given.

Hand-over settings (:class:`anima.ego.config.TrackedConfig`, picked on the validation takes carved from the
training split, ``experiments/ego_tracked_select.py``): ``smooth``, a Gaussian filter over PoseReg's states
before tracking, and ``max_joint_error``, the tracker env's fall threshold on the mean joint error.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.atomic import atomic_write_text
from anima.ego.config import TrackedConfig
from anima.ego.dataset import EgoSequence
from anima.ego.posereg import Estimator, sequence_metrics
from anima.ego.state import qpos_from_state, smooth_states
from anima.ego.world import HUMANOID
from anima.errors import CheckpointError, MalformedFileError
from anima.metrics.ego import mean_over_sequences
from anima.motion import Motion
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import ImitationConfig
from anima.track.follow import FollowedMotion, follow_motion

FORMAT = "anima.ego.failsafe/1"
VALUE_SETTINGS = ("smooth", "max_joint_error")
"""Settings that change the values the critic sees, so a calibration holds only for the ones it was made with."""


@dataclasses.dataclass
class Tracker:
    """The universal tracker as the ego loop uses it: its env config (with ``cfg.max_joint_error``) and policy,
    a weight fingerprint, and the settings of the hand-over (:class:`TrackedConfig`)."""

    env_cfg: ImitationConfig
    policy: GaussianMLPPolicy
    fingerprint: str
    cfg: TrackedConfig

    @classmethod
    def load(cls, cfg: TrackedConfig | None = None) -> Tracker:
        from anima.track.runs import load_tracker

        cfg = cfg or TrackedConfig()
        track_cfg, policy, _ = load_tracker(cfg.tracker)
        if track_cfg.humanoid != HUMANOID:
            raise CheckpointError(f"{cfg.tracker}: a tracker of {track_cfg.humanoid!r}; the head-camera data is on "
                                  f"{HUMANOID!r}")
        policy.eval()
        env_cfg = dataclasses.replace(track_cfg.env_config(), max_joint_error=cfg.max_joint_error)
        return cls(env_cfg, policy, weights_fingerprint(policy), cfg)


def weights_fingerprint(module: torch.nn.Module) -> str:
    """sha256 (first 16 hex digits) of a module's state (tensors as float32, so a float16-stored copy of the same
    weights matches; nested dicts such as a normalizer's statistics included)."""
    digest = hashlib.sha256()
    _digest_state(digest, module.state_dict())
    return digest.hexdigest()[:16]


def _digest_state(digest: Any, value: Any) -> None:
    if isinstance(value, dict):
        for key in sorted(value):
            digest.update(str(key).encode())
            _digest_state(digest, value[key])
    elif isinstance(value, torch.Tensor):
        digest.update(value.detach().float().contiguous().numpy().tobytes())
    elif isinstance(value, np.ndarray):
        digest.update(np.ascontiguousarray(value, dtype=np.float64).tobytes())
    else:
        digest.update(repr(value).encode())


class ValueWatch:
    """A ``stop_when`` rule for :func:`follow_motion`: records ``V(s_t)`` of every step and, with a
    ``threshold``, stops (resets) when it falls below it."""

    def __init__(self, threshold: float | None = None):
        self.threshold = threshold
        self.values: list[float] = []
        self.fired = 0

    @torch.no_grad()
    def __call__(self, obs: np.ndarray, policy: GaussianMLPPolicy) -> bool:
        value = float(policy.get_value(obs[None])[0])
        self.values.append(value)
        if self.threshold is not None and value < self.threshold:
            self.fired += 1
            return True
        return False


def estimate_motion(states: np.ndarray, fps: float, name: str) -> Motion:
    """PoseReg's states ``[T, 75]`` as a cmu08 Motion (path and heading integrated from the origin)."""
    from anima.humanoid import load_preset

    qpos = qpos_from_state(states, fps)
    return Motion(load_preset(HUMANOID), fps, qpos[:, :3], qpos[:, 3:7], qpos[:, 7:], name=name)


def follow_estimate(tracker: Tracker, states: np.ndarray, fps: float, name: str,
                    threshold: float | None = None) -> tuple[FollowedMotion, ValueWatch]:
    """The tracker following PoseReg's states of one take (smoothed by ``tracker.cfg.smooth``), with the fail-safe
    at ``threshold`` (None: off)."""
    watch = ValueWatch(threshold)
    motion = estimate_motion(smooth_states(states, tracker.cfg.smooth), fps, name)
    followed = follow_motion(tracker.policy, tracker.env_cfg, motion, stop_when=watch)
    return followed, watch


# ------------------------------------------------------------------------------------------------ calibration
def calibrate(est: Estimator, tracker: Tracker, seqs: list[EgoSequence]) -> dict[str, Any]:
    """``V_typical`` on training takes: the median value over every step of the tracker following PoseReg's
    estimates without a fail-safe (see the module docstring); the whole calibration record."""
    if not seqs:
        raise ValueError("calibration needs at least one training take")
    values, falls = [], 0
    for s in seqs:
        followed, watch = follow_estimate(tracker, est.states(s["flow"]), s.fps, s.name)
        values += watch.values
        falls += len(followed.resets)
    values = np.asarray(values)
    typical = float(np.median(values))
    quantiles = {f"q{q:02d}": float(np.percentile(values, q)) for q in (5, 25, 75, 95)}
    kappa = tracker.cfg.kappa
    return {"format": FORMAT, "typical_value": typical, "kappa": kappa, "threshold": kappa * typical,
            "mean_value": float(values.mean()), **quantiles, "steps": len(values), "takes": len(seqs),
            "falls": falls, "tracker": tracker.fingerprint, "posereg": weights_fingerprint(est.net),
            **{key: getattr(tracker.cfg, key) for key in VALUE_SETTINGS}}


def save_calibration(path: str | Path, record: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")


def load_threshold(path: str | Path, est: Estimator, tracker: Tracker) -> float:
    """The fail-safe threshold of a calibration file, checked against the tracker and PoseReg in use."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no fail-safe calibration (make one with `anima ego failsafe`)")
    try:
        record = json.loads(path.read_text())
        threshold = float(record["threshold"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise MalformedFileError(path, f"not a fail-safe calibration ({exc})") from exc
    if record.get("format") != FORMAT:
        raise MalformedFileError(path, f"format {record.get('format')!r}, expected {FORMAT!r}")
    in_use = {"tracker": tracker.fingerprint, "posereg": weights_fingerprint(est.net),
              **{key: getattr(tracker.cfg, key) for key in VALUE_SETTINGS}}
    for key, current in in_use.items():
        if record.get(key) != current:
            raise CheckpointError(f"{path}: calibrated for {key} {record.get(key)}, but the {key} in use is "
                                  f"{current}; recalibrate with `anima ego failsafe`")
    return threshold


# ------------------------------------------------------------------------------------------------ evaluation
def evaluate_tracked(est: Estimator, tracker: Tracker, seqs: list[EgoSequence],
                     threshold: float | None) -> dict[str, Any]:
    """Per-sequence and mean metrics of the simulated humanoid's angles, with reset counts, the mean magnitude of
    the tracker's residual root force (N: the non-physical help RFC gives) and the CPU time of the tracking part
    of the loop (policy + simulation, per frame)."""
    per_sequence, tracking_s = {}, 0.0
    for s in seqs:
        states = est.states(s["flow"])
        start = time.process_time()
        followed, watch = follow_estimate(tracker, states, s.fps, s.name, threshold)
        tracking_s += time.process_time() - start
        row = sequence_metrics(followed.sim_qpos[:, 7:], s["qpos"][:, 7:], s.fps)
        row.update(n_reset=float(len(followed.resets)), n_failsafe=float(watch.fired),
                   n_fall=float(len(followed.resets) - watch.fired), residual_force_n=followed.residual_force_n)
        per_sequence[s.name] = row
    frames = int(sum(s.num_frames for s in seqs))
    return {"metrics": mean_over_sequences(per_sequence.values()), "per_sequence": per_sequence,
            "sequences": len(seqs), "frames": frames, "tracking_ms_per_frame": 1e3 * tracking_s / max(frames, 1)}
