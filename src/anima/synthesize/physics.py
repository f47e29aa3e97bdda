"""The physics policy in the loop: kappa's forecasts tracked by the universal tracker, scored in feature space.

For a test window (30 past and 60 future feature frames), each of kappa's samples becomes one cmu08 reference
motion: the 30 past frames, integrated from the window's features, then the 60 forecast frames continuing
from the last past frame. The tracker (:func:`anima.track.follow.follow_motion`) follows it from its first
frame, so it starts on the past and enters the forecast from a simulated state; the simulated joint angles
of the 60 forecast frames, read back through :func:`~anima.synthesize.features.qpos_features`, are the
method's prediction, scored with the same MAE / FAE / APD as the kinematic models.

Rows (thesis ``rfc:table:abl``): ``anima`` (the tracker as shipped, not fine-tuned on generated segments),
``no_resforce`` (its residual forces zeroed) and ``no_addact`` (its residual target angles zeroed, so the PD
targets are the reference angles). A fall resets the humanoid onto the reference at that frame; the resets
are counted per row.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import torch

from anima.humanoid import load_preset
from anima.metrics.synthesis import synthesis_scores
from anima.motion.motion import Motion
from anima.motion.skeleton import Skeleton
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import ImitationConfig
from anima.synthesize.checkpoints import Predictor, joint_angles
from anima.synthesize.data import FPS, HUMANOID, PAST
from anima.synthesize.features import features_to_qpos, qpos_features, twist_heading, wrap_angle
from anima.track.follow import FollowedMotion, follow_motion

PHYSICS_ROWS: dict[str, dict[str, bool]] = {
    "anima": {},
    "no_resforce": {"residual": False},
    "no_addact": {"angle_residuals": False},
}
"""Method name -> the :func:`follow_motion` switches of that ablation."""


@functools.cache
def _skeleton() -> Skeleton:
    """The cmu08 skeleton, parsed once (its ASF takes ~50 ms; the dual loop makes a motion every segment)."""
    return load_preset(HUMANOID)


def qpos_motion(qpos: np.ndarray, name: str = "synthesized") -> Motion:
    """A cmu08 :class:`Motion` at 30 Hz of a qpos sequence ``[T, 7 + D]``; the hinge angles are wrapped to
    ``[-pi, pi)`` (the features unwrap them over time, the humanoid's joints do not turn full circles)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    return Motion(_skeleton(), FPS, qpos[:, :3].copy(), qpos[:, 3:7].copy(), wrap_angle(qpos[:, 7:]),
                  name=name)


def forecast_motion(past: np.ndarray, future: np.ndarray) -> np.ndarray:
    """qpos ``[PAST + F, 7 + D]`` of raw-unit past features ``[PAST, V]`` then a forecast ``[F, V]``.

    The past is integrated from the origin facing +x (tracking does not depend on where on the floor or
    which way the body starts), the forecast from the past's last frame.
    """
    past_qpos = features_to_qpos(past, np.zeros(3), 0.0, FPS)
    last = past_qpos[-1]
    future_qpos = features_to_qpos(future, last[:3], float(twist_heading(last[3:7])), FPS)
    return np.concatenate([past_qpos, future_qpos])


def simulated_angles(followed: FollowedMotion) -> np.ndarray:
    """The simulated hinge angles ``[F, D]`` of the frames after the past, in feature space."""
    return joint_angles(qpos_features(followed.sim_qpos[PAST - 1 :], FPS))


Follow = Callable[[Motion], FollowedMotion]


def tracked_window(predictor: Predictor, follow: Follow, window: np.ndarray, samples: int,
                   generator: torch.Generator) -> tuple[np.ndarray, int]:
    """(simulated angles ``[K, F, D]`` of ``samples`` tracked forecasts of ``window [PAST + F, V]``, resets)."""
    futures = predictor.forecast(window[None, :PAST], samples, generator)[0]
    angles, resets = [], 0
    for future in futures:
        followed = follow(qpos_motion(forecast_motion(window[:PAST], future)))
        angles.append(simulated_angles(followed))
        resets += len(followed.resets)
    return np.stack(angles), resets


def score_followed(predictor: Predictor, follow: Follow, windows: np.ndarray, samples: int,
                   seed: int = 0) -> dict[str, float]:
    """``{"mae", "fae", "apd", "resets", "tracked"}`` of kappa's samples of raw-unit windows
    ``[N, PAST + F, V]`` followed by ``follow`` (resets summed over the ``tracked = N * samples`` motions);
    kappa's latents come from a generator seeded with ``seed``."""
    if len(windows) == 0:
        raise ValueError("no windows to score")
    generator = torch.Generator().manual_seed(seed)
    tracked = [tracked_window(predictor, follow, w, samples, generator) for w in windows]
    scores = synthesis_scores(np.stack([a for a, _ in tracked]), joint_angles(windows[:, PAST:]))
    return {**scores, "resets": float(sum(r for _, r in tracked)), "tracked": float(len(windows) * samples)}


def score_tracked(predictor: Predictor, policy: GaussianMLPPolicy, env_cfg: ImitationConfig, windows: np.ndarray,
                  samples: int, seed: int = 0) -> dict[str, dict[str, float]]:
    """Every :data:`PHYSICS_ROWS` method on raw-unit windows ``[N, PAST + F, V]`` (:func:`score_followed`).

    Each row draws kappa's latents from a generator seeded with ``seed``, so the rows track the same
    forecasts and differ only in the tracker's switches.
    """
    results = {}
    for name, switches in PHYSICS_ROWS.items():

        def follow(motion: Motion, switches: dict[str, bool] = switches) -> FollowedMotion:
            return follow_motion(policy, env_cfg, motion, **switches)

        results[name] = score_followed(predictor, follow, windows, samples, seed)
    return results
