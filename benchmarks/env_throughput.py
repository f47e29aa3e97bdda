"""Policy steps/s of the imitation env against the raw ``mj_step`` bound of the same model, side by side.

Usage: ``python benchmarks/env_throughput.py [--steps 3000] [--rfc implicit] [--envs 16]``. The bound is
``raw mj_step rate / substeps``, measured in the same process on the env's own model from reference states.
The env runs ``--envs`` worlds batched in one process (as each rollout worker does in training) with
small random residual actions; "1 world" shows the unbatched cost. Then 2 processes of each, at once.
The last line is ``ratio: R`` for the single-worker, batched case (env rate / bound).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import mujoco
import numpy as np

from anima.sim.imitation import ImitationConfig, ImitationVecEnv


def env_rate(rfc: str, steps: int, num_envs: int, seed: int = 0) -> float:
    """Policy steps/s summed over the batch; finished worlds are reset as the rollout runner does."""
    env = ImitationVecEnv(ImitationConfig(rfc=rfc), num_envs)
    rng = np.random.default_rng(seed)
    shape = (max(steps // num_envs, 1), num_envs, *env.action_space.shape)
    actions = (0.02 * rng.standard_normal(shape)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step_batch(a)
        for i in np.flatnonzero(term | trunc):
            env.reset_one(i)
    return shape[0] * num_envs / (time.perf_counter() - t0)


def raw_rate(rfc: str, steps: int, num_envs: int = 1) -> float:
    """Raw mj_step rate of the env's model in policy steps/s (mj_step rate / substeps), from reference states."""
    env = ImitationVecEnv(ImitationConfig(rfc=rfc), 1)
    m, d = env.model, mujoco.MjData(env.model)
    n = steps * env.cfg.substeps
    chunk = env.cfg.substeps * 40  # restart from a reference state every 40 policy steps, like episodes do
    t0 = time.perf_counter()
    done = 0
    while done < n:
        d.qpos[:] = env.ref.qpos[0]
        d.qvel[:] = env.ref.qvel[0]
        d.ctrl[:] = env.ref.qpos[1, 7:]
        mujoco.mj_step(m, d, nstep=chunk)
        done += chunk
    return done / (time.perf_counter() - t0) / env.cfg.substeps  # in policy steps/s


def _worker(kind: str, rfc: str, steps: int, num_envs: int, out) -> None:
    out.put(env_rate(rfc, steps, num_envs) if kind == "env" else raw_rate(rfc, steps))


def parallel(kind: str, rfc: str, steps: int, num_envs: int, workers: int) -> float:
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(kind, rfc, steps, num_envs, q)) for _ in range(workers)]
    for p in procs:
        p.start()
    rates = [q.get() for _ in procs]
    for p in procs:
        p.join()
    return float(sum(rates))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rfc", default="implicit")
    ap.add_argument("--envs", type=int, default=16, help="worlds batched in one process")
    ap.add_argument("--rounds", type=int, default=9, help="alternating short env/raw measurements")
    args = ap.parse_args()
    # many short alternating measurements, so that load from other processes hits env and raw alike;
    # each round gives one ratio, and the medians are reported
    chunk = max(args.steps // args.rounds, 2 * args.envs)
    single, batched, raw, ratios = [], [], [], []
    for _ in range(args.rounds):
        r = raw_rate(args.rfc, chunk)
        e = env_rate(args.rfc, chunk, args.envs)
        r2 = raw_rate(args.rfc, chunk)
        single.append(env_rate(args.rfc, max(chunk // 4, 20), 1))
        raw += [r, r2]
        batched.append(e)
        ratios.append(e / (0.5 * (r + r2)))
    s1, e1, r1 = (float(np.median(x)) for x in (single, batched, raw))
    print(f"raw mj_step bound, 1 process: {r1:,.0f} policy steps/s (15 substeps of dt 1/450)", flush=True)
    print(f"1 worker, 1 world   : {s1:,.0f} policy steps/s, ratio {s1 / r1:.3f}", flush=True)
    print(f"1 worker, {args.envs} worlds : {e1:,.0f} policy steps/s, ratio {float(np.median(ratios)):.3f} "
          f"(median of {args.rounds} paired rounds)", flush=True)
    e2 = parallel("env", args.rfc, args.steps, args.envs, 2)
    r2 = parallel("raw", args.rfc, args.steps, 1, 2)
    print(f"2 workers, {args.envs} worlds each: {e2:,.0f} policy steps/s vs raw bound {r2:,.0f}, ratio {e2 / r2:.3f}",
          flush=True)
    print(f"ratio: {float(np.median(ratios)):.3f}")


if __name__ == "__main__":
    main()
