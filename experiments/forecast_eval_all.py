"""Evaluate every shipped forecasting checkpoint (K = 50) and regenerate the tables of docs/results/forecast.md.

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/forecast_eval_all.py > runs/forecast/eval_all.json
    python3 experiments/forecast_eval_all.py --markdown runs/forecast/eval_all.json   # the tables from it

Runs the exact commands quoted in the results document, one subprocess each (so each figure comes from the
command printed next to it), plus the zero-velocity reference, training times and epochs read from the
shipped checkpoints, the DSF greedy-DPP subset sizes at a few test-time qualities omega, how much each
sampler's codes move with the context (``context_spread``), and how much each CVAE uses its latent
(``posterior_usage``, on the test windows).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DATASETS = ("humaneva", "cmu")
MODELS = ("cvae", "dsf", "dlow")
METRICS = ("apd", "ade", "fde", "mmade", "mmfde")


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
    from anima.forecast.evaluate import context_spread, posterior_usage, shipped_checkpoint, zero_velocity_metrics
    from anima.forecast.models import Forecaster

    torch.set_num_threads(1)
    data = load_dataset(dataset)
    t_his = data.spec.t_his
    out: dict = {"zero_velocity": zero_velocity_metrics(data), "train": {}, "context_spread": {}}
    for model in MODELS:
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
        fc = Forecaster.load(shipped_checkpoint(dataset, model))
        if model == "cvae":
            out["posterior_usage"] = posterior_usage(fc.cvae, data.test_windows, t_his)
        else:
            out["context_spread"][model] = context_spread(fc, data.test_windows[:, :t_his])
    fc = Forecaster.load(shipped_checkpoint(dataset, "dsf"))
    past = data.test_windows[:32, :t_his]  # greedy MAP is O(N^2) log-dets per window: 32 windows
    out["dsf_greedy_subset_size"] = {
        str(omega): float(np.mean([len(s) for s in fc.dsf_select(past, omega)])) for omega in (1.0, 2.0, 5.0)
    }
    return out


def evaluate_all() -> dict:
    results: dict = {}
    for dataset in DATASETS:
        results[dataset] = {"models": {}}
        for model in MODELS:
            cmd = f"python3 -m anima.forecast.commands eval --dataset {dataset} --model {model} --samples 50 --json"
            results[dataset]["models"][model] = run(cmd)
            print(json.dumps({dataset: {model: results[dataset]["models"][model]}}), file=sys.stderr, flush=True)
        results[dataset].update(extras(dataset))
    return results


def markdown(results: dict) -> str:
    """The per-dataset metric tables of docs/results/forecast.md from :func:`evaluate_all`'s output."""
    lines = []
    for dataset in DATASETS:
        res = results[dataset]
        lines += [f"### {dataset}, K = 50, test", "", "| Method | APD | ADE | FDE | MMADE | MMFDE | command |",
                  "|---|---|---|---|---|---|---|"]
        zv = res["zero_velocity"]
        lines.append("| Zero velocity | " + " | ".join(f"{zv[m]:.3f}" for m in METRICS)
                     + " | `zero_velocity_metrics` |")
        for model in MODELS:
            r = res["models"][model]
            cmd = r["command"].replace("python3 -m anima.forecast.commands", "anima forecast")
            lines.append(f"| {model} (shipped) | " + " | ".join(f"{r[m]:.3f}" for m in METRICS) + f" | `{cmd}` |")
        spread = res["context_spread"]
        lines += ["", "| sampler | codes' std across test contexts | across the K maps |", "|---|---|---|"]
        lines += [f"| {m} | {spread[m]['across_contexts']:.2e} | {spread[m]['across_maps']:.3f} |" for m in spread]
        usage = res["posterior_usage"]
        lines += ["", f"CVAE posterior KL {usage['posterior_kl']:.1f} nats per test window, "
                  f"{usage['active_dims']} active latent dimensions.", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", type=Path, default=None, help="print the tables of this earlier JSON output")
    args = ap.parse_args()
    if args.markdown:
        print(markdown(json.loads(args.markdown.read_text())))
        return 0
    print(json.dumps(evaluate_all(), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
