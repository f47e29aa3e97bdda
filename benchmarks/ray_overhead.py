"""Policy steps/s of the Ray rollout backend against the process backend, side by side on this machine.

Usage: ``python benchmarks/ray_overhead.py [--workers 2] [--envs-per-worker 16] [--steps 2048] [--rounds 5]``.

Both samplers run the imitation env (the shipped walk, RFC implicit, batched worlds per worker) with the
default PPO policy, ``--workers`` workers each: process workers (``fork``, started first, before Ray's
threads exist) and Ray actors on a local Ray instance with ``--workers`` CPUs. Each round collects
``--steps`` policy steps with one sampler, then the same iteration (same seeds, so the very same work) with
the other; rounds alternate so that load from other processes hits both alike, and each round checks the
two rollouts are equal. Timed: the whole ``collect`` call, i.e. broadcasting the policy state, stepping,
and bringing the arrays back to the trainer. Medians are printed; the last line is ``ratio: R`` = the
median over rounds of Ray rate / process rate (1.0 = no overhead; the target is >= 0.9).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from anima.imitate.train import env_factory
from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, default_policy_kwargs
from anima.rl.rollout import ParallelSampler, Rollout, make_envs
from anima.sim.imitation import ImitationConfig


def timed_collect(sampler, policy: GaussianMLPPolicy, iteration: int, horizon: int) -> tuple[float, Rollout]:
    t0 = time.perf_counter()
    ro = sampler.collect(policy, iteration, horizon)
    return ro.horizon * ro.num_envs / (time.perf_counter() - t0), ro


def same_rollout(a: Rollout, b: Rollout) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("obs", "actions", "rewards", "terminated"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="rollout workers of each backend")
    ap.add_argument("--envs-per-worker", type=int, default=16, help="worlds batched in each worker")
    ap.add_argument("--steps", type=int, default=2048, help="policy steps per round (over all envs)")
    ap.add_argument("--rounds", type=int, default=5, help="alternating process/Ray measurements")
    args = ap.parse_args()
    torch.set_num_threads(1)
    env_fn = env_factory(ImitationConfig())
    probe = make_envs(env_fn, 1)
    policy = GaussianMLPPolicy(int(np.prod(probe.observation_space.shape)), int(np.prod(probe.action_space.shape)),
                               **default_policy_kwargs(PPOConfig()))
    num_envs = args.workers * args.envs_per_worker
    horizon = -(-args.steps // num_envs)
    process = ParallelSampler(env_fn, policy, args.workers, args.envs_per_worker, seed=0)  # fork before Ray starts
    from anima.rl.ray_backend import RaySampler

    ray_sampler = RaySampler(env_fn, policy, args.workers, args.envs_per_worker, seed=0)
    try:
        timed_collect(process, policy, 0, 8)  # warm-up: first-call costs of both
        timed_collect(ray_sampler, policy, 0, 8)
        proc_rates, ray_rates, equal = [], [], []
        for k in range(1, args.rounds + 1):
            first, second = (process, ray_sampler) if k % 2 else (ray_sampler, process)  # alternate who goes first
            rate_a, ro_a = timed_collect(first, policy, k, horizon)
            rate_b, ro_b = timed_collect(second, policy, k, horizon)
            proc_rate, ray_rate = (rate_a, rate_b) if first is process else (rate_b, rate_a)
            proc_rates.append(proc_rate)
            ray_rates.append(ray_rate)
            equal.append(same_rollout(ro_a, ro_b))
            print(f"round {k}: process {proc_rate:,.0f}  ray {ray_rate:,.0f} policy steps/s", flush=True)
    finally:
        process.close()
        ray_sampler.close()
    ratio = float(np.median(np.array(ray_rates) / np.array(proc_rates)))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; {args.workers} workers x "
          f"{args.envs_per_worker} worlds, {horizon * num_envs} policy steps per round, {args.rounds} rounds")
    print(f"process backend: {np.median(proc_rates):,.0f} policy steps/s (median)")
    print(f"ray backend: {np.median(ray_rates):,.0f} policy steps/s (median); same rollouts: {all(equal)}")
    print(f"ratio: {ratio:.3f}")


if __name__ == "__main__":
    main()
