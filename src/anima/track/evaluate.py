"""Evaluate a tracker on a library: every clip tracked once from its first frame with the mean action.

Per clip: success (:func:`anima.metrics.imitation.imitation_success`: the whole clip, no fall, mean joint
error under 0.5 m on every frame) and root-relative MPJPE over the frames it tracked. Summary: the success
rate over clips, MPJPE / global MPJPE / acceleration error over all tracked frames (frame-weighted), the
mean residual force, and the success rate of the same episodes with the residual forces zeroed.

Long clips (over ``long_clip_seconds``): the clip is also tracked with a reset to the reference at every
fall, as a user replaying a long motion would; ``recovery_rate`` is the fraction of those resets after
which the policy tracked at least ``recovery_seconds`` (or the rest of the clip) before its next fall.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from anima.errors import MalformedFileError
from anima.imitate.evaluate import Episode, run_episode
from anima.metrics.imitation import acceleration_error_mm, imitation_success, mpjpe_global_mm, mpjpe_mm
from anima.rl import GaussianMLPPolicy
from anima.sim.imitation import ImitationEnv
from anima.track.config import TrackConfig
from anima.track.library import Library


def _success(e: Episode) -> bool:
    return imitation_success(e.sim_positions, e.ref_positions, e.fell, e.expected_frames)


def resets_and_recoveries(policy: GaussianMLPPolicy, env: ImitationEnv, clip: int,
                          recovery_frames: int) -> tuple[int, int]:
    """(resets, recoveries) tracking ``clip`` to its end with a reset to the reference at every fall."""
    last = int(env.vec.ref.clip_frames[clip]) - 1
    start, resets, recoveries = 0, 0, 0
    while start < last:
        episode = run_episode(policy, env, clip=clip, start_frame=start)
        tracked = len(episode.sim_positions) - 1
        if resets and (tracked >= recovery_frames or not episode.fell):
            recoveries += 1
        if not episode.fell:
            break
        resets += 1
        start += max(tracked, 1)
    return resets, recoveries


def read_categories(path: str | Path) -> dict[str, str]:
    """Clip name -> motion category from a CSV with ``clip`` and ``category`` columns (a dataset manifest)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if not {"clip", "category"} <= set(reader.fieldnames or ()):
            raise MalformedFileError(path, "needs the columns clip and category", line=1)
        return {row["clip"]: row["category"] for row in reader}


def by_category(per_clip: list[dict], categories: dict[str, str]) -> dict[str, dict]:
    """Success rate and MPJPE (weighted by tracked frames) per category; unlisted clips are ``other``."""
    groups: dict[str, list[dict]] = {}
    for clip in per_clip:
        groups.setdefault(categories.get(clip["name"], "other"), []).append(clip)
    return {name: {"clips": len(clips), "success_rate": float(np.mean([c["success"] for c in clips])),
                   "mpjpe_mm": float(np.average([c["mpjpe_mm"] for c in clips],
                                                weights=[c["tracked_frames"] for c in clips]))}
            for name, clips in sorted(groups.items())}


def evaluate_tracker(cfg: TrackConfig, policy: GaussianMLPPolicy, library: Library,
                     long_clip_seconds: float = 10.0, recovery_seconds: float = 2.0) -> dict:
    env_cfg = cfg.env_config()
    env = ImitationEnv(env_cfg, motions=library.motions)
    per_clip, helped, unaided = [], [], []
    resets = recoveries = long_clips = 0
    for c, name in enumerate(library.names):
        e = run_episode(policy, env, clip=c)
        u = run_episode(policy, env, clip=c, residual=False)
        helped.append(e)
        unaided.append(u)
        per_clip.append({"name": name, "path": str(library.paths[c]), "frames": e.expected_frames,
                         "tracked_frames": len(e.sim_positions), "success": _success(e),
                         "mpjpe_mm": round(mpjpe_mm(e.sim_positions, e.ref_positions), 2)})
        if e.expected_frames > long_clip_seconds * env_cfg.policy_hz:
            long_clips += 1
            r, k = resets_and_recoveries(policy, env, c, round(recovery_seconds * env_cfg.policy_hz))
            resets, recoveries = resets + r, recoveries + k
    env.close()
    sim = np.concatenate([e.sim_positions for e in helped])
    ref = np.concatenate([e.ref_positions for e in helped])
    frames = np.array([len(e.sim_positions) for e in helped], dtype=float)
    return {
        "clips": len(per_clip),
        "frames": int(sum(p["frames"] for p in per_clip)),
        "success_rate": float(np.mean([p["success"] for p in per_clip])),
        "mpjpe_mm": mpjpe_mm(sim, ref),
        "mpjpe_global_mm": mpjpe_global_mm(sim, ref),
        "accel_err": float(np.average([acceleration_error_mm(e.sim_positions, e.ref_positions) for e in helped],
                                      weights=frames)),
        "residual_force_n": float(np.average([e.residual_force for e in helped], weights=frames)),
        "success_rate_no_residual": float(np.mean([_success(u) for u in unaided])),
        "long_clips": long_clips,
        "resets_on_long_clips": resets,
        "recovery_rate": recoveries / resets if resets else None,
        "skipped": len(library.skipped),
        "per_clip": per_clip,
    }
