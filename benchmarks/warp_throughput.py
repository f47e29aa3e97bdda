"""Physics throughput of MuJoCo Warp against MuJoCo C (``mujoco.batch``) vs the number of worlds, side by side.

Usage: ``python benchmarks/warp_throughput.py [--worlds 1,4,16] [--steps 10] [--rounds 3] [--device cpu|cuda:0]
[--threads 1] [--arrays numpy|torch]``. On a GPU try ``--worlds 64,512,4096 --arrays torch``.

Model: the imitation env's cmu08 humanoid with its floor-contact sensors (``ImitationVecEnv``'s model).
For each world count both backends hold the same worlds, started at spread reference frames of the default
walk clip; a round resets them there and runs ``--steps`` policy steps (15 substeps of 1/450 s each, the
env's rate) of PD tracking of the reference plus fixed Gaussian noise, the same inputs for both backends.
Only the ``step`` calls are timed: Warp's kernel compilation, CUDA graph capture and first step are a
warm-up outside the timing; on a GPU each timed step ends with the device synchronized (``--arrays numpy``
includes the host copies the numpy env needs, ``--arrays torch`` keeps everything on the device). Rounds
alternate C and Warp so that load from other processes hits both alike; medians are printed, in policy
steps/s (worlds x policy steps per second; x15 for physics substeps/s), and the ratio Warp / C.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.sim.physics import BatchPhysics
from anima.sim.warp_physics import WarpPhysics, default_device


def start_frames(env: ImitationVecEnv, num_worlds: int) -> np.ndarray:
    """Reference frames spread over the clip, one per world."""
    return np.linspace(0, env.ref.num_frames - 3, num_worlds).astype(np.int64)


def run_round(physics, env: ImitationVecEnv, starts: np.ndarray, controls: np.ndarray) -> float:
    """Policy steps/s of ``physics`` over the steps of ``controls`` [steps, N, nu] from ``starts``."""
    physics.set_state(np.arange(len(starts)), env.ref.qpos[starts], env.ref.qvel[starts])
    elapsed = 0.0
    for ctrl in controls:
        physics.ctrl[:] = ctrl
        t0 = time.perf_counter()
        physics.step(env.cfg.substeps)
        synchronize(physics)
        elapsed += time.perf_counter() - t0
    return controls.shape[0] * len(starts) / elapsed


def synchronize(physics) -> None:
    """Wait for a GPU backend's queued kernels (numpy arrays already waited for their copies)."""
    device = getattr(physics, "device", None)
    if device is not None and device.is_cuda:
        import warp as wp

        wp.synchronize_device(device)


def tracking_controls(env: ImitationVecEnv, starts: np.ndarray, steps: int, noise: float) -> np.ndarray:
    rng = np.random.default_rng(0)
    frames = np.minimum(starts[None] + np.arange(1, steps + 1)[:, None], env.ref.num_frames - 1)
    targets = env.ref.qpos[frames, 7:]
    return targets + noise * rng.standard_normal(targets.shape)


def measure(env: ImitationVecEnv, num_worlds: int, args: argparse.Namespace) -> tuple[float, float]:
    """Median policy steps/s of (MuJoCo C, MuJoCo Warp) for ``num_worlds`` worlds."""
    starts = start_frames(env, num_worlds)
    controls = tracking_controls(env, starts, args.steps, args.noise)
    c = BatchPhysics(env.model, num_worlds, nthread=args.threads)
    w = WarpPhysics(env.model, num_worlds, device=args.device, arrays=args.arrays)
    warp_controls = controls
    if args.arrays == "torch":
        import torch

        warp_controls = torch.as_tensor(controls, dtype=torch.float32, device=w.qpos.device)
    run_round(w, env, starts, warp_controls[:2])  # warm-up: kernels compiled or loaded, CUDA graph captured
    c_rates, w_rates = [], []
    for _ in range(args.rounds):
        c_rates.append(run_round(c, env, starts, controls))
        w_rates.append(run_round(w, env, starts, warp_controls))
    return float(np.median(c_rates)), float(np.median(w_rates))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="1,4,16", help="comma-separated world counts")
    ap.add_argument("--steps", type=int, default=10, help="policy steps per round")
    ap.add_argument("--rounds", type=int, default=3, help="alternating C/Warp measurements (median)")
    ap.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    ap.add_argument("--threads", type=int, default=1, help="threads of mujoco.batch")
    ap.add_argument("--arrays", choices=("numpy", "torch"), default="numpy", help="Warp backend's arrays")
    ap.add_argument("--noise", type=float, default=0.1, help="PD target noise (rad)")
    args = ap.parse_args()
    env = ImitationVecEnv(ImitationConfig(), 1)
    device = args.device or default_device()
    print(f"model: {env.model.nbody - 1} bodies, {env.model.nv} DoFs, {env.cfg.substeps} substeps of "
          f"dt {env.model.opt.timestep:.5f}; C: mujoco.batch, {args.threads} thread(s); Warp: {device}, "
          f"{args.arrays} arrays; {args.steps} policy steps x {args.rounds} rounds", flush=True)
    print(f"{'worlds':>7} {'C steps/s':>12} {'Warp steps/s':>13} {'Warp/C':>7}")
    for num_worlds in (int(n) for n in args.worlds.split(",")):
        c_rate, w_rate = measure(env, num_worlds, args)
        print(f"{num_worlds:>7} {c_rate:>12,.0f} {w_rate:>13,.1f} {w_rate / c_rate:>7.3f}", flush=True)


if __name__ == "__main__":
    main()
