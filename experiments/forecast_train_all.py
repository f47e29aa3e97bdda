"""Reproduce the shipped forecasting checkpoints: CVAE -> DLow -> DSF on HumanEva-I, then on CMU; resumable.

    OMP_NUM_THREADS=1 nohup nice -n 19 python3 experiments/forecast_train_all.py > runs/forecast/train_all.log 2>&1 &

Each stage trains into ``runs/forecast/<run name>`` (DSF and DLow over that dataset's CVAE run, i.e. its
best-validation ``best.pt``). Before a fresh stage, a few optimization steps are timed and the epoch count is
set so the stage fits its budget (the learning-rate schedule then ends where the stage ends); ``max_minutes``
(1.3 x the budget) is a safety stop when the machine gets slower. Killed and restarted, the script resumes the
unfinished stage from its last epoch checkpoint and skips finished ones. The budgets add up to the issue's
1.5 h of CPU; ``--scale`` multiplies them.

Recipe (issue 11): the CVAE with the authors' non-residual (300, 200) decoder and their beta_vae = 0.01 on both
datasets (0.1 looked better on HumanEva-I after 20 validation epochs, but over the full 367-epoch stage its
posterior collapsed on validation: KL 1.5 nats, 2 active dimensions, prior APD 0.82, failing issue 11's check;
docs/results/forecast.md); DLow and DSF samplers 256 wide
with unscaled heads at lr 2e-4; on HumanEva-I lambda_d in {50 (the thesis weight), 100, 200}, shipped by
``choose_run`` on validation (CMU: 50 only). Every choice is made on the validation
split carved out of the training sequences (``anima.forecast.data.carve_validation``): each run keeps its
lowest-validation-loss epoch as ``best.pt``. ``--ship`` then copies a stage's ``best.pt`` (float16, no
optimizer state) to ``src/anima/assets/pretrained/forecast/<dataset>_<model>.pt``; the shipped files of
before issue 11 were trained on all of ``Train/*`` (validation windows included), so they are not compared
on validation.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.config import config_from_dict
from anima.forecast.config import TrainConfig
from anima.forecast.data import load_dataset
from anima.forecast.models import resolve_checkpoint, shipped_payload
from anima.forecast.train import _Task, train
from anima.paths import PRETRAINED

RUNS = Path("runs/forecast")
# (dataset, model, budget minutes, config overrides, run name); "epochs" in the overrides skips the
# timing trial and fixes the epoch count.
STAGES = [
    ("humaneva", "cvae", 20.0, {"dec_mlp": (300, 200), "residual": False}, "humaneva_cvae"),
    ("humaneva", "dlow", 20.0, {}, "humaneva_dlow"),
    # lambda_d on validation: the thesis's 50 and two stronger diversity weights, the same 28 epochs as the first
    ("humaneva", "dlow", 20.0, {"lambda_d": 100.0, "epochs": 28}, "humaneva_dlow_ld100"),
    ("humaneva", "dlow", 20.0, {"lambda_d": 200.0, "epochs": 28}, "humaneva_dlow_ld200"),
    ("humaneva", "dsf", 12.0, {}, "humaneva_dsf"),
    ("cmu", "cvae", 15.0, {"dec_mlp": (300, 200), "residual": False}, "cmu_cvae"),
    ("cmu", "dlow", 15.0, {}, "cmu_dlow"),
    ("cmu", "dsf", 8.0, {}, "cmu_dsf"),
]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def seconds_per_epoch(cfg: TrainConfig, data) -> float:
    """Time a few optimization steps of ``cfg`` (after one warm-up step) -> seconds per epoch."""
    task = _Task(cfg, data)
    opt = torch.optim.Adam([p for p in task.net.parameters() if p.requires_grad], lr=cfg.lr)
    rng = np.random.default_rng(123)
    times = []
    for _ in range(4):
        start = time.perf_counter()
        loss, _ = task.loss(torch.from_numpy(data.sample_train(cfg.batch_size, rng)))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - start)
    steps = max(1, cfg.windows_per_epoch // cfg.batch_size)
    return steps * float(np.median(times[1:]))


def run_stage(dataset: str, model: str, budget: float, overrides: dict, name: str, data) -> Path:
    out = RUNS / name
    ckpt = out / "checkpoint.pt"
    base = {"dataset": dataset, "model": model, **overrides}
    if model != "cvae":
        base["cvae"] = str(RUNS / f"{dataset}_cvae")
    resume = ckpt.is_file() and (out / "config.json").is_file()
    if resume:
        cfg = config_from_dict(TrainConfig, json.loads((out / "config.json").read_text()))
        state = load_checkpoint(ckpt)
        if state["epoch"] >= cfg.epochs:
            log(f"{dataset} {model}: finished earlier ({state['epoch']} epochs, {state['train_seconds']:.0f} s)")
            return out
        log(f"{dataset} {model}: resuming at epoch {state['epoch']}/{cfg.epochs}")
    elif "epochs" in overrides:
        cfg = config_from_dict(TrainConfig, base).resolved()
        log(f"{dataset} {model} ({name}): {cfg.epochs} epochs (fixed)")
    else:
        cfg = config_from_dict(TrainConfig, base).resolved()
        per_epoch = seconds_per_epoch(cfg, data)
        epochs = max(2, int(60 * budget / (1.1 * per_epoch)))
        cfg = dataclasses.replace(cfg, epochs=epochs, max_minutes=1.3 * budget)
        log(f"{dataset} {model}: {per_epoch:.2f} s/epoch measured -> {epochs} epochs for {budget} min")

    def progress(rec: dict) -> None:
        if rec["epoch"] % 10 == 0 or rec["epoch"] == cfg.epochs or model != "cvae":
            terms = " ".join(f"{k}={v:.4g}" for k, v in rec.items() if k not in ("epoch", "train_seconds", "lr"))
            log(f"  {dataset} {model} epoch {rec['epoch']}/{cfg.epochs} [{rec['train_seconds']:.0f} s] {terms}")

    result = train(cfg, out, resume=resume, progress=progress, data=data)
    log(f"{dataset} {model}: {result.epochs_done} epochs, {result.train_seconds:.1f} s of training")
    return out


# issue 11's accuracy targets; among the runs of one (dataset, model) that meet them on validation, the most
# diverse (highest validation APD) ships; when none meets them, the most accurate (lowest validation ADE)
ACCURACY_LIMITS = {"val_ade": 0.26, "val_fde": 0.28, "val_mmade": 0.37, "val_mmfde": 0.35}


def best_epoch_record(run: Path) -> dict:
    """The validation record of the epoch ``best.pt`` holds (the run's lowest validation loss)."""
    records = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    return min((r for r in records if "val_loss" in r), key=lambda r: r["val_loss"])


def choose_run(runs: list[Path]) -> Path:
    records = {run: best_epoch_record(run) for run in runs}
    accurate = [run for run, r in records.items() if all(r[k] <= v for k, v in ACCURACY_LIMITS.items())]
    if accurate:
        chosen = max(accurate, key=lambda run: records[run]["val_apd"])
    else:
        chosen = min(runs, key=lambda run: records[run]["val_ade"])
    for run, r in records.items():
        mark = "*" if run == chosen else " "
        log(f" {mark} {run.name}: " + " ".join(f"{k}={r[k]:.4f}" for k in ("val_apd", *ACCURACY_LIMITS)))
    return chosen


def ship(run: Path, dataset: str, model: str, ship_dir: Path = PRETRAINED / "forecast") -> Path:
    payload = load_checkpoint(resolve_checkpoint(run))
    small = shipped_payload(payload)
    small["cvae_source"] = f"{dataset}_cvae.pt" if model != "cvae" else None
    dest = Path(ship_dir) / f"{dataset}_{model}.pt"
    save_checkpoint(dest, small)
    log(f"shipped {dest} ({dest.stat().st_size / 1e6:.2f} MB)")
    return dest


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("humaneva", "cmu"), default=None)
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every stage budget")
    parser.add_argument("--ship", action="store_true", help="copy each finished stage's best.pt to --ship-dir")
    parser.add_argument("--ship-dir", type=Path, default=PRETRAINED / "forecast", help="where shipped copies go")
    parser.add_argument("--runs", nargs="*", default=None, help="train only these stages (run names)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    RUNS.mkdir(parents=True, exist_ok=True)
    cache: dict[str, object] = {}
    candidates: dict[tuple[str, str], list[Path]] = {}
    for dataset, model, budget, overrides, name in STAGES:
        if (args.only and dataset != args.only) or (args.runs is not None and name not in args.runs):
            continue
        if dataset not in cache:
            cache[dataset] = load_dataset(dataset)
        run = run_stage(dataset, model, budget * args.scale, overrides, name, cache[dataset])
        candidates.setdefault((dataset, model), []).append(run)
    if args.ship:  # a CVAE before the samplers trained over it, as in STAGES
        for (dataset, model), runs in candidates.items():
            ship(choose_run(runs), dataset, model, args.ship_dir)
    log("all stages done")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
