"""Inference time per window at K = 20 for the shipped AgentFormer checkpoints (1 CPU thread).

Usage: ``OMP_NUM_THREADS=1 python experiments/traj_timing.py [--scenes eth ...] [--windows 100]``. For each
scene, ``--windows`` test windows spread over the sequence are forecast one at a time (batch of one window,
all its agents, K = 20 samples: encoder, sampler or prior, 12 autoregressive decoder steps); prints one JSON
line per scene with the mean and median seconds per window and the mean agent count. The batched figure
(many windows per forward pass) is ``seconds_per_window`` of ``anima traj eval --json``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch


def main() -> None:
    from anima.traj.batching import collate
    from anima.traj.commands import resolve_checkpoint
    from anima.traj.data import load_split
    from anima.traj.inference import load_forecast

    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="*", default=["eth", "hotel", "univ", "zara1", "zara2"])
    ap.add_argument("--windows", type=int, default=100)
    ap.add_argument("--samples", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for scene in args.scenes:
        fc = load_forecast(resolve_checkpoint(None, scene))
        windows = load_split(scene, "test")
        idx = np.linspace(0, len(windows) - 1, min(args.windows, len(windows))).round().astype(int)
        chosen = [windows[i] for i in idx]
        fc(*(lambda b: (b.obs, b.valid))(collate(chosen[:1], with_future=False)), args.samples)  # warm-up
        times = []
        for w in chosen:
            batch = collate([w], with_future=False)
            t0 = time.perf_counter()
            fc(batch.obs, batch.valid, args.samples)
            times.append(time.perf_counter() - t0)
        print(json.dumps({"scene": scene, "samples": args.samples, "windows": len(chosen),
                          "mean_agents": round(float(np.mean([w.num_agents for w in chosen])), 2),
                          "mean_s_per_window": round(float(np.mean(times)), 5),
                          "median_s_per_window": round(float(np.median(times)), 5)}), flush=True)


if __name__ == "__main__":
    main()
