"""Policy steps/s of the imitation env against the raw ``mj_step`` bound of the same model, side by side.

Usage: ``python benchmarks/env_throughput.py [--envs 32] [--steps 100] [--rounds 7] [--rfc implicit]
[--clock wall|cpu]``.

Each round first runs the env: ``--envs`` worlds batched in one process (as each rollout worker does in
training, 1 thread), ``--steps`` policy steps with small random actions, finished worlds reset as the
rollout runner does (``reset_many`` of the worlds that finished; ``reset_one`` each for an env without
it), and records every world's state and inputs before every step. Then the raw bound replays exactly
those states: ``--envs`` separate ``MjData`` of the env's own model (contact sensors included), stepped
round-robin with the same substeps on the same thread; only the ``mj_step`` calls are timed (the state
copies that set up each call are not). Rounds alternate env and raw so that load from other processes hits
both alike; the medians are printed. The last line is ``ratio: R`` = env rate / raw bound (1.0 = the env
costs nothing beyond physics). A second ratio compares against ``mujoco.batch`` stepping the same states
with no env around it (the backend's own floor).

The line before it is the env's own cost: the time per batched step outside the physics call (the
physics call timed inside the env round), the number that speed work on observations, rewards and resets
moves, with the part of it spent in resets (as the rollout runner makes them: one ``reset_many`` call
for the worlds that finished a step) and the resets per step. ``--clock cpu`` times with this process's
CPU time instead of wall time: on a machine shared with other jobs, the share of a core each round gets
changes from second to second, and the CPU time of the process does not count the time it waited (cache
and memory contention still count).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import mujoco
import numpy as np

from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.sim.physics import BatchPhysics

Clock = Callable[[], float]
CLOCKS: dict[str, Clock] = {"wall": time.perf_counter, "cpu": time.process_time}

def reset_finished(env: ImitationVecEnv, done: np.ndarray) -> None:
    """The resets of the worlds ``done`` as the rollout runner makes them (``EnvRunner._reset_finished``):
    one ``reset_many`` call, or one ``reset_one`` each for an env without it (older code, for comparisons)."""
    if hasattr(env, "reset_many"):
        if len(done):
            env.reset_many(done)
    else:
        for i in done:
            env.reset_one(i)


def env_round(env: ImitationVecEnv, steps: int, rng: np.random.Generator,
              clock: Clock = time.perf_counter) -> tuple[float, dict[str, np.ndarray]]:
    """Env policy steps/s over ``steps`` batched steps, and the recorded pre-step states [steps, N, ...].
    ``env_round.outside_physics`` holds the time per batched step spent outside the physics call,
    ``env_round.resets`` the part of it spent in resets and ``env_round.reset_count`` the resets."""
    phys = env.physics
    record = {name: [] for name in ("qpos", "qvel", "ctrl", "qfrc_applied")}
    actions = (0.05 * rng.standard_normal((steps, env.num_envs, *env.action_space.shape))).astype(np.float32)
    elapsed, in_physics, in_resets, count = 0.0, [0.0], 0.0, 0
    physics_step = phys.step

    def timed_physics_step(nstep: int) -> np.ndarray:
        start = clock()
        blew_up = physics_step(nstep)
        in_physics[0] += clock() - start
        return blew_up

    phys.step = timed_physics_step  # shadows the method for this round only
    for a in actions:
        for name in ("qpos", "qvel"):  # untimed: the bound replays the states the env really visits
            record[name].append(getattr(phys, name).copy())
        t0 = clock()
        _, _, term, trunc, _ = env.step_batch(a)
        t1 = clock()
        for name in ("ctrl", "qfrc_applied"):  # the inputs this step applied
            record[name].append(getattr(phys, name).copy())
        t2 = clock()
        done = np.flatnonzero(term | trunc)
        reset_finished(env, done)
        count += len(done)
        t3 = clock()
        elapsed += (t1 - t0) + (t3 - t2)
        in_resets += t3 - t2
    del phys.step
    env_round.outside_physics = (elapsed - in_physics[0]) / steps
    env_round.resets, env_round.reset_count = in_resets / steps, count / steps
    return steps * env.num_envs / elapsed, {name: np.array(v) for name, v in record.items()}


def raw_round(model: mujoco.MjModel, states: dict[str, np.ndarray], substeps: int, datas: list,
              clock: Clock = time.perf_counter) -> float:
    """Policy steps/s of round-robin ``mj_step`` over N MjData replaying the recorded states."""
    elapsed = 0.0
    steps, n = states["qpos"].shape[:2]
    for k in range(steps):
        for i, d in enumerate(datas):
            d.qpos[:], d.qvel[:] = states["qpos"][k, i], states["qvel"][k, i]
            d.ctrl[:], d.qfrc_applied[:] = states["ctrl"][k, i], states["qfrc_applied"][k, i]
            t0 = clock()
            mujoco.mj_step(model, d, nstep=substeps)
            elapsed += clock() - t0
    return steps * n / elapsed


def batch_round(physics: BatchPhysics, states: dict[str, np.ndarray], substeps: int,
                clock: Clock = time.perf_counter) -> float:
    """Policy steps/s of ``mujoco.batch`` alone (one call per step) on the same recorded states."""
    elapsed = 0.0
    for k in range(states["qpos"].shape[0]):
        for name in ("qpos", "qvel", "ctrl", "qfrc_applied"):
            getattr(physics, name)[:] = states[name][k]
        t0 = clock()
        physics.step(substeps)
        elapsed += clock() - t0
    return states["qpos"].shape[0] * physics.num_worlds / elapsed


def measure(env: ImitationVecEnv, backend: BatchPhysics, rounds: int, steps: int,
            clock: Clock = time.perf_counter) -> tuple[float, ...]:
    """Medians over alternating rounds: env rate, raw bound, ``mujoco.batch`` alone, and the median of the
    per-round env / raw ratios."""
    datas = [mujoco.MjData(env.model) for _ in range(env.num_envs)]
    rng = np.random.default_rng(0)
    env_round(env, 20, rng)  # warm-up
    env_rates, raw_rates, batch_rates = [], [], []
    measure.outside_physics, measure.resets, measure.reset_count = [], [], []
    for _ in range(rounds):
        rate, states = env_round(env, steps, rng, clock)
        env_rates.append(rate)
        measure.outside_physics.append(env_round.outside_physics)
        measure.resets.append(env_round.resets)
        measure.reset_count.append(env_round.reset_count)
        raw_rates.append(raw_round(env.model, states, env.cfg.substeps, datas, clock))
        batch_rates.append(batch_round(backend, states, env.cfg.substeps, clock))
    ratio = float(np.median(np.array(env_rates) / np.array(raw_rates)))
    return (*(float(np.median(x)) for x in (env_rates, raw_rates, batch_rates)), ratio)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=32, help="worlds batched in one process")
    ap.add_argument("--steps", type=int, default=100, help="policy steps per round")
    ap.add_argument("--rounds", type=int, default=7, help="alternating env/raw measurements")
    ap.add_argument("--rfc", default="implicit")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="wall", help="wall time, or this process's CPU time")
    args = ap.parse_args()
    env = ImitationVecEnv(ImitationConfig(rfc=args.rfc), args.envs)
    e, r, b, ratio = measure(env, BatchPhysics(env.model, args.envs), args.rounds, args.steps, CLOCKS[args.clock])
    print(f"model: {env.model.nbody - 1} bodies, {env.model.nv} DoFs, {env.cfg.substeps} substeps of "
          f"dt {env.model.opt.timestep:.5f}, {args.envs} worlds, rfc={args.rfc}, {args.clock} clock", flush=True)
    print(f"raw mj_step bound ({args.envs} MjData round-robin, visited states): {r:,.0f} policy steps/s")
    print(f"mujoco.batch alone (same states): {b:,.0f} policy steps/s, ratio to raw {b / r:.3f}")
    print(f"env (1 worker, {args.envs} worlds): {e:,.0f} policy steps/s, ratio to batch alone {e / b:.3f}")
    print(f"env time outside the physics call (observation, reward, resets): "
          f"{np.median(measure.outside_physics) * 1e3:.2f} ms per batched step, of which resets "
          f"{np.median(measure.resets) * 1e3:.2f} ms ({np.median(measure.reset_count):.2f} resets per step)")
    print(f"ratio: {ratio:.3f}")


if __name__ == "__main__":
    main()
