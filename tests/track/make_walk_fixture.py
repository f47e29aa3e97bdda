"""Record a few steps of the single-clip imitation env (the walk) into ``fixtures/walk_c1277ed.npz``.

Run once at commit c1277ed (``python tests/track/make_walk_fixture.py``); ``test_single_clip_unchanged``
then checks that the env still computes these observations and rewards (``tests/golden.py``: to 1e-8 across
CPUs, bit for bit with ``ANIMA_GOLDEN_EXACT=1``), so policies trained on that commit keep working on the
multi-clip env.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.sim.imitation import ImitationConfig, ImitationVecEnv

FIXTURE = Path(__file__).parent / "fixtures" / "walk_c1277ed.npz"
STARTS = (0, 37, 80)
STEPS = 6
SEED_RESET = 5  # world 2 is reset once more with this seed: the random start frame must not change


def record(rfc: str) -> dict[str, np.ndarray]:
    env = ImitationVecEnv(ImitationConfig(rfc=rfc), len(STARTS))
    first = np.stack([env.reset_one(i, start_frame=s) for i, s in enumerate(STARTS)])
    rng = np.random.default_rng(0)
    obs, rewards, terminated, errors = [first], [], [], []
    for _ in range(STEPS):
        actions = 0.05 * rng.standard_normal((len(STARTS), *env.action_space.shape))
        o, r, term, _trunc, info = env.step_batch(actions.astype(np.float32))
        obs.append(o)
        rewards.append(r)
        terminated.append(term)
        errors.append(info["joint_error"])
    reseeded = env.reset_one(2, seed=SEED_RESET)
    return {f"{rfc}_obs": np.stack(obs), f"{rfc}_reward": np.stack(rewards),
            f"{rfc}_terminated": np.stack(terminated), f"{rfc}_joint_error": np.stack(errors),
            f"{rfc}_reseeded_obs": reseeded, f"{rfc}_reseeded_start": np.array(env.episode_start[2])}


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    for rfc in ("implicit", "none", "explicit"):
        arrays.update(record(rfc))
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(FIXTURE, **arrays)
    print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    main()
