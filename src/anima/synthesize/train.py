"""Training loop of kappa, erd and aclstm: validation-picked, atomically checkpointed, exactly resumable.

``train(cfg, out_dir, resume, data)`` draws ``cfg.batch_size`` training windows per Adam step. Every
``cfg.val_every`` steps (and when it stops) it scores the model on the validation windows (never the test
split) with the task's own metric, the mean angle error (:func:`anima.synthesize.evaluate.score_windows`,
fixed latents), writes ``out_dir/checkpoint.pt`` (model, optimizer, RNG states, step, CPU seconds) and, when
the validation MAE is the lowest so far, ``out_dir/best.pt``; one JSON line per pass goes to
``out_dir/log.jsonl``. It stops after ``cfg.steps`` steps or once ``cfg.minutes`` of CPU time
(``time.process_time``, validation included) are spent. ``resume=True`` continues from ``checkpoint.pt``
exactly as the uninterrupted run would have (same windows, same latents, same weights).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.atomic import atomic_write_text
from anima.checkpoint import load_checkpoint, restore_rng_state, rng_state, save_checkpoint
from anima.config import config_to_dict
from anima.errors import ConfigError
from anima.synthesize.checkpoints import FORMAT, Predictor
from anima.synthesize.config import TrainConfig
from anima.synthesize.data import FPS, FUTURE, PAST, SynthData
from anima.synthesize.evaluate import score_windows, spread_subset
from anima.synthesize.models import build_model, default_arch

Progress = Callable[[dict[str, Any]], None]


@dataclasses.dataclass
class TrainResult:
    out_dir: Path
    steps: int
    cpu_seconds: float
    best_val_mae: float


def _payload(cfg: TrainConfig, data: SynthData, arch: dict[str, Any], model: torch.nn.Module) -> dict[str, Any]:
    return {
        "format": FORMAT, "model": cfg.model, "protocol": cfg.protocol, "arch": arch, "state": model.state_dict(),
        "normalizer": data.normalizer.to_dict(), "feature_names": list(data.names), "fps": FPS, "past": PAST,
        "future": FUTURE, "config": config_to_dict(cfg),
    }


def _validate(payload: dict[str, Any], windows: np.ndarray, samples: int) -> dict[str, float]:
    scores = score_windows(Predictor(payload), windows, samples=samples, seed=0)
    return {f"val_{k}": v for k, v in scores.items()}


def train(cfg: TrainConfig, out_dir: str | Path, resume: bool = False, data: SynthData | None = None,
          progress: Progress | None = None) -> TrainResult:
    """Train ``cfg.model`` on ``cfg.protocol`` into ``out_dir`` (module docstring)."""
    from anima.synthesize.data import load_protocol

    out_dir = Path(out_dir)
    ckpt_path = out_dir / "checkpoint.pt"
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = data if data is not None else load_protocol(cfg.protocol)
    if data.protocol != cfg.protocol:
        raise ConfigError(f"data of protocol {data.protocol!r} given for a {cfg.protocol!r} run")
    arch = default_arch(cfg.model, data.dim, cfg)
    model = build_model(cfg.model, arch)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    step, cpu, best = 0, 0.0, float("inf")
    if resume:
        state = load_checkpoint(ckpt_path) if ckpt_path.is_file() else None
        if state is None:
            raise FileNotFoundError(f"{ckpt_path}: nothing to resume")
        if (state["model"], state["protocol"]) != (cfg.model, cfg.protocol):
            raise ConfigError(f"{ckpt_path} holds a {state['protocol']} {state['model']} run")
        model.load_state_dict(state["state"])
        opt.load_state_dict(state["optimizer"])
        restore_rng_state(rng, state["rng"])
        step, cpu, best = state["step"], state["cpu_seconds"], state["best_val_mae"]
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out_dir / "config.json", json.dumps(config_to_dict(cfg), indent=2))
    val_windows = spread_subset(data.val_windows, cfg.val_windows)
    if len(val_windows) == 0:
        raise ConfigError(f"protocol {cfg.protocol}: the validation split has no window")
    budget = None if cfg.minutes is None else 60.0 * cfg.minutes
    model.train()
    while step < cfg.steps and (budget is None or cpu < budget):
        start = time.process_time()
        batch = torch.from_numpy(data.sample_train(cfg.batch_size, rng))
        loss, terms = model.loss(batch, cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        step += 1
        stopping = step >= cfg.steps or (budget is not None and cpu + time.process_time() - start >= budget)
        if step % cfg.val_every == 0 or stopping:
            payload = _payload(cfg, data, arch, model)
            val = _validate(payload, val_windows, cfg.val_samples)
            cpu += time.process_time() - start
            summary = {"step": step, "cpu_seconds": cpu, "val": val}
            if val["val_mae"] < best:
                best = val["val_mae"]
                save_checkpoint(out_dir / "best.pt", {**payload, **summary})
            save_checkpoint(ckpt_path, {**payload, **summary, "optimizer": opt.state_dict(),
                                        "rng": rng_state(rng), "best_val_mae": best})
            record = {"step": step, "cpu_seconds": round(cpu, 1), "loss": loss.item(), **terms, **val}
            with open(out_dir / "log.jsonl", "a") as f:
                f.write(json.dumps(record) + "\n")
            if progress:
                progress(record)
        else:
            cpu += time.process_time() - start
    return TrainResult(out_dir, step, cpu, best)
