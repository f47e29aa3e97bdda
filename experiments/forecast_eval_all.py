"""Evaluate every shipped forecasting checkpoint (K = 50) and collect the figures of docs/results/forecast.md.

    OMP_NUM_THREADS=1 python3 experiments/forecast_eval_all.py > runs/forecast/eval_all.json

Runs the exact commands quoted in the results document, one subprocess each (so each figure comes from the
command printed next to it), plus the zero-velocity reference, training times and epochs read from the
shipped checkpoints, and the DSF greedy-DPP subset sizes at a few test-time qualities omega.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import time

import numpy as np

# Extra runs (not shipped) evaluated from their run directories.
VARIANTS = {"humaneva": {"dlow_ld100": "runs/forecast/humaneva_dlow_ld100"}}


def run(cmd: str) -> dict:
    start = time.perf_counter()
    out = subprocess.run(shlex.split(cmd), capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["command"] = cmd
    res["wall_seconds"] = round(time.perf_counter() - start, 2)
    return res


def extras(dataset: str) -> dict:
    import torch

    from anima.checkpoint import load_checkpoint
    from anima.forecast.data import load_dataset
    from anima.forecast.evaluate import shipped_checkpoint, zero_velocity_metrics
    from anima.forecast.models import Forecaster

    torch.set_num_threads(1)
    data = load_dataset(dataset)
    out: dict = {"zero_velocity": zero_velocity_metrics(data), "train": {}}
    for model in ("cvae", "dlow", "dsf"):
        p = load_checkpoint(shipped_checkpoint(dataset, model))
        cfg = p["config"]
        out["train"][model] = {
            "epochs": p["epoch"],
            "train_seconds": round(p["train_seconds"], 1),
            "windows_per_epoch": cfg["windows_per_epoch"],
            "batch_size": cfg["batch_size"],
            "lr": cfg["lr"],
            "last": p.get("last", {}),
        }
    fc = Forecaster.load(shipped_checkpoint(dataset, "dsf"))
    past = data.test_windows[:32, : data.spec.t_his]  # greedy MAP is O(N^2) log-dets per window: 32 windows
    sizes = {}
    for omega in (1.0, 2.0, 5.0):
        picks = fc.dsf_select(past, omega)
        sizes[str(omega)] = float(np.mean([len(s) for s in picks]))
    out["dsf_greedy_subset_size"] = sizes
    return out


def main() -> int:
    py = "python3"
    results: dict = {}
    for dataset in ("humaneva", "cmu"):
        results[dataset] = {"models": {}}
        for model in ("cvae", "dsf", "dlow"):
            cmd = f"{py} -m anima.forecast.commands eval --dataset {dataset} --model {model} --samples 50 --json"
            results[dataset]["models"][model] = run(cmd)
            print(json.dumps({dataset: {model: results[dataset]["models"][model]}}), file=sys.stderr, flush=True)
        for name, run_dir in VARIANTS.get(dataset, {}).items():
            cmd = f"{py} -m anima.forecast.commands eval --dataset {dataset} --model dlow --run {run_dir}"
            cmd += " --samples 50 --json"
            results[dataset]["models"][name] = run(cmd)
        results[dataset].update(extras(dataset))
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
