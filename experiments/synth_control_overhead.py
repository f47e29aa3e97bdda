"""What the dual loop adds to a step: CPU ms per step of 8 worlds, DualLoopEnv vs the ImitationVecEnv it wraps.

    nice -n 19 python3 experiments/synth_control_overhead.py [--steps 600] [--profile 400]

Both step the shipped tracker's tracking env with the tracker's mean actions (one batched policy call per
step, as in a rollout) and reset finished worlds as the rollout runner does. The plain env follows 61-frame
training-clip windows of the mix protocol; the dual loop follows kappa's segments from the same clips
(one kappa call per world at a reset, one per seam, shared by the worlds at the same seam).
``--profile N``: instead, cProfile's 25 most expensive calls (cumulative) of N steps of the dual loop.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np
import torch

from anima.sim.imitation import ImitationVecEnv
from anima.synthesize.checkpoints import Predictor, shipped_path
from anima.synthesize.control import SLOT, DualLoopEnv, training_pasts
from anima.synthesize.physics import qpos_motion
from anima.track.runs import load_tracker


def cpu_ms_per_step(env, policy, steps: int) -> tuple[float, int]:
    """(CPU ms per step, episodes ended) of ``steps`` mean-action steps with runner-style resets."""
    obs = np.stack([env.reset_one(i, seed=i) for i in range(env.num_envs)])
    ended, start = 0, time.process_time()
    for _ in range(steps):
        with torch.no_grad():
            action = policy.mean_action(torch.as_tensor(obs)).numpy()
        obs, _, term, trunc, _ = env.step_batch(action)
        for i in np.flatnonzero(term | trunc):
            obs[i] = env.reset_one(i, None)
            ended += 1
    return 1e3 * (time.process_time() - start) / steps, ended


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--profile", type=int, default=0, help="profile this many dual-loop steps instead")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg, policy, _ = load_tracker("tracker")
    pasts = training_pasts("mix")
    windows = [qpos_motion(p[:SLOT], f"clip {k}") for k, p in enumerate(pasts) if len(p) >= SLOT]
    plain = ImitationVecEnv(cfg.env_config(), args.envs, motions=windows)
    dual = DualLoopEnv(cfg.env_config(), args.envs, Predictor.load(shipped_path("mix", "kappa")), pasts)
    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(cpu_ms_per_step, dual, policy, args.profile)
        pstats.Stats(profiler).sort_stats("cumulative").print_stats(25)
        return
    for name, env in (("ImitationVecEnv", plain), ("DualLoopEnv", dual)):
        ms, ended = cpu_ms_per_step(env, policy, args.steps)
        print(f"{name}: {ms:.2f} CPU ms per step of {args.envs} worlds ({ended} episodes ended in {args.steps} steps)")


if __name__ == "__main__":
    main()
