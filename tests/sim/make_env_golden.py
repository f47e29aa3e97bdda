"""Record short batched rollouts of the imitation env into ``fixtures/env_golden.npz``.

Run once at a commit whose env is the reference (``python tests/sim/make_env_golden.py``; recorded at
cb279db; the ``tracking_cyclic`` case at 5993a76, the commit before the env's device path, with
``python tests/sim/make_env_golden.py tracking_cyclic``, which adds one case and keeps the others);
``test_env_golden`` then checks that the env still computes these arrays (to 1e-8 across CPUs, bit for bit
with ``ANIMA_GOLDEN_EXACT=1`` on the recording machine) for the
paths the speed work touches: both observations (imitation with phase, tracking with future frames over a
library of two clips, also as loops: cyclic clips wrap with root offsets), every RFC mode, every info key,
random starts and the resets of finished worlds as the rollout runner does them, and the simulated states.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from anima.humanoid import retarget
from anima.humanoid.presets import humanoid_skeleton
from anima.motion import load_motion
from anima.sim.imitation import DEFAULT_CLIP, DEFAULT_SKELETON, ImitationConfig, ImitationVecEnv

FIXTURE = Path(__file__).parent / "fixtures" / "env_golden.npz"
WORLDS = 3
STEPS = 14
ACTION_NOISE = 1.0  # large enough that some worlds fall and are reset within the rollout
CASES = {
    "imitation_implicit": ImitationConfig(rfc="implicit"),
    "imitation_none": ImitationConfig(rfc="none"),
    "imitation_explicit": ImitationConfig(rfc="explicit"),
    "tracking_implicit": ImitationConfig(observation="tracking", phase_obs=False, segment_seconds=0.4,
                                         future_frames=(1, 3, 9)),
    "tracking_cyclic": ImitationConfig(observation="tracking", phase_obs=False, future_frames=(1, 3, 9)),
}


def tracking_motions() -> list:
    """Two stretches of the shipped walk on its humanoid: a library of two clips."""
    source = load_motion(DEFAULT_CLIP, skeleton=DEFAULT_SKELETON)
    skeleton = humanoid_skeleton("auto", source)
    return [retarget(source.slice(first, first + 90), skeleton) for first in (0, 250)]


def cyclic_motions() -> list:
    """The two clips of :func:`tracking_motions` as loops (about 23 policy frames each, so the rollout's
    episodes and future frames wrap, with root offsets)."""
    return [dataclasses.replace(motion, cyclic=True) for motion in tracking_motions()]


MOTIONS = {"tracking_implicit": tracking_motions, "tracking_cyclic": cyclic_motions}  # the others: cfg.clip


def record(case: str) -> dict[str, np.ndarray]:
    """Observations, rewards, flags, info and states of ``STEPS`` steps of ``WORLDS`` worlds; finished
    worlds are reset with ``reset_one(i)`` (a random start from the world's own generator)."""
    cfg = CASES[case]
    env = ImitationVecEnv(cfg, WORLDS, MOTIONS[case]() if case in MOTIONS else None)
    rng = np.random.default_rng(3)
    out: dict[str, list] = {"obs": [env.observe()], "qpos": [], "qvel": [], "reward": [], "terminated": [],
                            "truncated": [], "reset_obs": [], "reset_world": [], "episode_start": []}
    for _ in range(STEPS):
        actions = ACTION_NOISE * rng.standard_normal((WORLDS, *env.action_space.shape))
        obs, reward, terminated, truncated, info = env.step_batch(actions.astype(np.float32))
        for key, value in {"obs": obs, "qpos": env.physics.qpos.copy(), "qvel": env.physics.qvel.copy(),
                           "reward": reward, "terminated": terminated, "truncated": truncated, **info}.items():
            out.setdefault(key, []).append(value)
        for i in np.flatnonzero(terminated | truncated):
            out["reset_obs"].append(env.reset_one(int(i)))
            out["reset_world"].append(i)
        out["episode_start"].append(env.episode_start.copy())
    return {f"{case}/{key}": np.stack(value) if value else np.zeros(0) for key, value in out.items()}


def main(cases: list[str]) -> None:
    """Record ``cases`` (default: all) into the fixture, keeping the other cases' arrays."""
    arrays: dict[str, np.ndarray] = dict(np.load(FIXTURE)) if cases and FIXTURE.is_file() else {}
    for case in cases or CASES:
        arrays = {k: v for k, v in arrays.items() if not k.startswith(f"{case}/")} | record(case)
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    partial = FIXTURE.with_name(FIXTURE.stem + ".partial.npz")
    np.savez_compressed(partial, **arrays)
    partial.replace(FIXTURE)  # atomic: a failed run leaves the old fixture
    print(f"wrote {FIXTURE}: {sum(a.nbytes for a in arrays.values()) / 1e3:.0f} kB of arrays")


if __name__ == "__main__":
    main(sys.argv[1:])
