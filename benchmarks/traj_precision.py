"""Time one AgentFormer stage-1 training step in float32 against bfloat16 autocast, rounds interleaved.

    OMP_NUM_THREADS=1 python3 benchmarks/traj_precision.py [--agents 64] [--rounds 3]

The model is the width ``experiments/traj_train_all.py`` trains (d_model 128, 8 heads, FFN 256, MLPs
(256, 128)), on the first batch of eth's training windows; forward and backward, one thread. Prints the
median seconds per step of each precision and their ratio. bfloat16 only pays where the CPU has
AMX or AVX512-BF16; elsewhere the ratio drops below 1.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from anima.traj.config import ModelConfig, TrainConfig
from anima.traj.data import load_split
from anima.traj.model import AgentFormer
from anima.traj.train import collate, plan_batches, stage1_loss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=64, help="padded agent slots of the batch")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = TrainConfig(scene="eth", agents_per_batch=args.agents)
    model = AgentFormer(ModelConfig(d_model=128, num_heads=8, ff_dim=256, mlp_hidden=(256, 128)))
    windows = load_split("eth", "train")[:: cfg.train_stride]
    sizes = np.array([min(w.num_agents, cfg.max_train_agents) for w in windows])
    plan = plan_batches(sizes, cfg.agents_per_batch, np.random.default_rng(0))
    batch = collate([windows[i] for i in plan[0]], cfg.max_train_agents, np.random.default_rng(1), cfg.rotate)

    def step(bf16: bool) -> float:
        torch.manual_seed(0)
        start = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = stage1_loss(model, batch, cfg)
        model.zero_grad(set_to_none=True)
        loss.backward()
        return time.perf_counter() - start

    step(False), step(True)  # warm-up
    times: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(args.rounds):
        for bf16 in (False, True):
            times[bf16].append(step(bf16))
    fp32, bf16 = np.median(times[False]), np.median(times[True])
    print(f"float32 {fp32:.3f} s/step, bfloat16 {bf16:.3f} s/step, ratio {fp32 / bf16:.2f}")


if __name__ == "__main__":
    main()
