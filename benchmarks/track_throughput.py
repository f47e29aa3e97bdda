"""Policy steps/s of the multi-clip tracking env against the raw ``mj_step`` bound of the same model.

Usage: ``python benchmarks/track_throughput.py --clips LIST|DIR... [--envs 32] [--steps 100] [--rounds 7]
[--future 1,2,4,8,15] [--cache-dir DIR]``.

The same measurement as ``benchmarks/env_throughput.py`` (whose round functions it reuses), on the
tracking env: ``--envs`` worlds, each on its own clip and start drawn from the library, observing the
future reference frames ``--future``. The last line is ``ratio: R`` = env rate / raw bound.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import CLOCKS, measure

from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.sim.physics import BatchPhysics
from anima.track.library import load_library


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", nargs="+", required=True, help="clip files, folders, globs or list files")
    ap.add_argument("--envs", type=int, default=32, help="worlds batched in one process")
    ap.add_argument("--steps", type=int, default=100, help="policy steps per round")
    ap.add_argument("--rounds", type=int, default=7, help="alternating env/raw measurements")
    ap.add_argument("--future", default="1,2,4,8,15", help="future reference frames observed")
    ap.add_argument("--rfc", default="implicit")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="wall", help="wall time, or this process's CPU time")
    args = ap.parse_args()
    library = load_library(args.clips, cache_dir=args.cache_dir)
    cfg = ImitationConfig(rfc=args.rfc, observation="tracking", phase_obs=False, segment_seconds=2.0,
                          future_frames=tuple(int(k) for k in args.future.split(",")))
    env = ImitationVecEnv(cfg, args.envs, library.motions)
    e, r, b, ratio = measure(env, BatchPhysics(env.model, args.envs, velocities=True), args.rounds, args.steps,
                           CLOCKS[args.clock])
    print(f"library: {len(library.motions)} clips, {library.frames} frames at 30 Hz, {len(library.skipped)} skipped; "
          f"observation {env.observation_space.shape[0]} numbers (future frames {args.future})", flush=True)
    print(f"model: {env.model.nbody - 1} bodies, {env.model.nv} DoFs, {cfg.substeps} substeps, {args.envs} worlds, "
          f"{args.clock} clock")
    print(f"raw mj_step bound ({args.envs} MjData round-robin, visited states): {r:,.0f} policy steps/s")
    print(f"mujoco.batch alone (same states, velocity stage): {b:,.0f} policy steps/s, ratio to raw {b / r:.3f}")
    print(f"tracking env (1 worker, {args.envs} worlds): {e:,.0f} policy steps/s, ratio to batch alone {e / b:.3f}")
    print(f"ratio: {ratio:.3f}")


if __name__ == "__main__":
    main()
