"""Endless synthesis over several seeds: falls, foot sliding, residual force, and APD of 2 s segments across seeds.

    nice -n 19 python3 experiments/synth_endless.py --seed 0 --minutes 2 [--retries R] [--recovery mocap|reference]
                                                    [--out OUT]  # per seed
    nice -n 19 python3 experiments/synth_endless.py --report --seeds 0 1 2 3 4 [--out OUT]
    nice -n 19 python3 experiments/synth_endless.py --kinematic --minutes 2   # kappa alone, same starts

Each seed runs exactly what ``anima synthesize --seed S --minutes M --json`` runs (shipped mix kappa, shipped
tracker, the shipped walk 02_01 from a seeded frame, recovering from its windows after a fall) and saves
``OUT/seed{S}.npz`` atomically (a finished seed is skipped when run again). ``--report`` prints every
seed's summary, the totals and, per 2 s window index k, the APD across seeds of the k-th simulated 2 s
window's joint angles (feature space, radians; the same ``segment_apd`` as the forecast tables), next to
that of the generated references.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from anima.atomic import atomic_path
from anima.metrics.synthesis import segment_apd
from anima.synthesize.checkpoints import Predictor, joint_angles, shipped_path
from anima.synthesize.config import RECOVERIES
from anima.synthesize.data import FPS, FUTURE
from anima.synthesize.endless import clip_qpos, start_frames, summary, synthesize
from anima.synthesize.features import qpos_features
from anima.synthesize.kinematic import kinematic_rollout
from anima.track.runs import load_tracker


def run_seed(out: Path, seed: int, minutes: float, tracker: str, retries: int, recovery: str) -> None:
    path = out / f"seed{seed}.npz"
    if path.is_file():
        print(f"seed {seed}: done already ({path})")
        return
    torch.set_num_threads(1)
    cfg, policy, _ = load_tracker(tracker)
    predictor = Predictor.load(shipped_path("mix", "kappa"))
    segments = math.ceil(minutes * 60.0 * FPS / FUTURE)
    cpu = time.process_time()
    clip = clip_qpos()
    result = synthesize(predictor, policy, cfg.env_config(), start_frames(clip, seed), segments, seed, retries,
                        recover_from=clip if recovery == "mocap" else None)
    stats = {**summary(result), "cpu_seconds": time.process_time() - cpu}
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        np.savez(tmp, sim_qpos=result.sim_qpos, ref_qpos=result.ref_qpos, fall_frames=np.asarray(result.fall_frames),
                 summary=json.dumps(stats))
    print(f"seed {seed}: {json.dumps(stats)}")


def segment_angles(qpos: np.ndarray) -> np.ndarray:
    """``[K, 60, D]``: the joint angles of each 2 s segment (feature space, continuous within a segment)."""
    count = (len(qpos) - 1) // FUTURE
    return np.stack([joint_angles(qpos_features(qpos[k * FUTURE : (k + 1) * FUTURE + 1], FPS)) for k in range(count)])


def drift(qpos: np.ndarray, label: str) -> None:
    """Root height, horizontal speed and tilt of a motion per 20 s block (means over its frames): how far it
    has drifted from the start walk (upright tilt is ~1.57 rad on cmu08, whose rest root is turned 90 deg)."""
    feats = qpos_features(qpos, FPS)
    block = 10 * FUTURE
    rows = [feats[b : b + block] for b in range(0, len(feats) - block + 1, block)]
    cells = [f"z {r[:, 0].mean():.2f} m, {np.linalg.norm(r[:, 3:5], axis=1).mean():.2f} m/s, tilt "
             f"{np.linalg.norm(r[:, 1:3], axis=1).mean():.2f}" for r in rows]
    print(f"  {label}: " + " | ".join(cells))


def kinematic_drift(seeds: list[int], minutes: float) -> None:
    """The same seeds' starts rolled out by kappa alone (no physics), for comparison with the simulated runs."""
    torch.set_num_threads(1)
    predictor = Predictor.load(shipped_path("mix", "kappa"))
    for seed in seeds:
        start = start_frames(clip_qpos(), seed)
        rolled = kinematic_rollout(predictor, start, math.ceil(minutes * 60.0 * FPS / FUTURE), seed)
        drift(np.concatenate([start[-1:], rolled]), f"seed {seed} kappa alone")


def report(out: Path, seeds: list[int]) -> None:
    runs = {s: np.load(out / f"seed{s}.npz") for s in seeds}
    stats = {s: json.loads(str(r["summary"])) for s, r in runs.items()}
    for s in seeds:
        falls = runs[s]["fall_frames"]
        first = f"{falls[0] / FPS:.1f} s" if len(falls) else "never"
        blocks = np.bincount(falls // (10 * FUTURE), minlength=(len(runs[s]["sim_qpos"]) - 1) // (10 * FUTURE))
        print(f"seed {s}: {json.dumps(stats[s])}; first fall at {first}; falls per 20 s: {blocks.tolist()}")
    minutes = sum(v["sim_minutes"] for v in stats.values())
    falls = sum(v["falls"] for v in stats.values())
    print(f"total: {minutes:.2f} simulated minutes over {len(seeds)} seeds, {falls} falls "
          f"({falls / minutes:.1f} per minute), {sum(v['cpu_seconds'] for v in stats.values()):.0f} CPU s")
    print(f"foot sliding {np.mean([v['foot_sliding_mm'] for v in stats.values()]):.2f} mm/frame, residual force "
          f"{np.mean([v['residual_force_n'] for v in stats.values()]):.1f} N (means over seeds)")
    for s in seeds:
        drift(runs[s]["sim_qpos"], f"seed {s} simulated")
    for key in ("sim_qpos", "ref_qpos"):
        angles = np.stack([segment_angles(r[key]) for r in runs.values()], axis=1)  # [K, seeds, 60, D]
        apd = [segment_apd(a) for a in angles]
        print(f"APD across seeds of 2 s segments ({key[:3]}): mean {np.mean(apd):.3f} over {len(apd)} segments, "
              f"first five {' '.join(f'{a:.2f}' for a in apd[:5])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, help="run this seed")
    parser.add_argument("--minutes", type=float, default=2.0, help="simulated minutes per seed")
    parser.add_argument("--tracker", default="tracker")
    parser.add_argument("--retries", type=int, default=0, help="lookahead re-proposals per segment (0: plain loop)")
    parser.add_argument("--recovery", choices=RECOVERIES, default="mocap", help="what follows a fall "
                        "(anima synthesize --recovery; 'reference': the plain loop of the earlier rows)")
    parser.add_argument("--out", type=Path, default=Path("runs/synth/endless"), help="folder of the seeds' results")
    parser.add_argument("--report", action="store_true", help="summarize the saved seeds")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--kinematic", action="store_true", help="drift of kappa alone (no physics) from the seeds")
    args = parser.parse_args()
    if args.report:
        report(args.out, args.seeds)
    elif args.kinematic:
        kinematic_drift(args.seeds, args.minutes)
    elif args.seed is not None:
        run_seed(args.out, args.seed, args.minutes, args.tracker, args.retries, args.recovery)
    else:
        parser.error("give --seed S or --report")


if __name__ == "__main__":
    main()
