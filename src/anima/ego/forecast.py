"""Egocentric forecasting baselines (thesis ch. 7, digest §7.1.10 and §7.6): the future body from the past video.

Every method sees only the past ``past`` frames (1 s) of the head-camera video, through PoseReg (its BiLSTM run
over those frames alone, so nothing of the future leaks in), and predicts the next ``future`` frames (3 s) of
the 32 cmu08 hinge angles:

- ``hold``: PoseReg's estimate of the last past frame, held (the PoseReg-then-extrapolate baseline at order
  zero; a constant-velocity extrapolation of a jittery estimate diverges within a second);
- ``erd`` and ``aclstm``: the next-frame predictors of :mod:`anima.synthesize.models` (ERD: MLP encoder, LSTM,
  MLP decoder, noisy teacher forcing; acLSTM: stacked LSTM trained auto-conditioned), reused as they are, on
  standardized hinge angles. They are trained on the ground-truth angles of the training takes (random
  ``past + future`` windows; validation takes carved out by :func:`anima.ego.posereg.split_train_val`, the best
  validation ``e_pose_3s`` kept) and, as in the thesis, fed PoseReg's estimate of the past at test time. The
  rollout is this module's own (the synthesize rollout is fixed at its 60 future frames).

Test windows (digest §7.3): a forecast starts every ``stride`` frames (1 s) from frame ``past`` while a whole
``future`` fits in the take; ``e_pose_1s`` / ``e_pose_3s`` (:func:`anima.metrics.ego.e_pose_horizon`, hands
left out) are averaged over a take's windows, then over takes. The thesis's forecasting policy (a recurrent
policy in physics with a decayed reward) is not built.

Checkpoint ``RUN/forecast.pt`` (atomic, every ``steps_per_round`` steps; ``--resume`` continues exactly):
``format`` "anima.ego.forecast/1", ``model``, ``arch``, angle ``mean``/``std``, weights, best weights and
validation score, optimizer, RNG states, step, CPU seconds, config.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from anima.checkpoint import load_checkpoint, rng_state, save_checkpoint
from anima.config import config_to_dict
from anima.ego.config import ForecastConfig
from anima.ego.dataset import EgoSequence, load_folder
from anima.ego.posereg import Estimator, metric_dofs, resume_training, split_train_val
from anima.ego.state import ANGLES
from anima.errors import CheckpointError
from anima.metrics.ego import e_pose_horizon, mean_over_sequences
from anima.synthesize.models import build_model, default_arch

FORMAT = "anima.ego.forecast/1"
CHECKPOINT = "forecast.pt"
HORIZONS = {"e_pose_1s": 1.0, "e_pose_3s": 3.0}
Forecaster = Callable[[np.ndarray, int], np.ndarray]
"""``(past angles [P, 32], future frames) -> future angles [F, 32]``."""


def window_starts(frames: int, past: int, future: int, stride: int) -> list[int]:
    """First forecast frames of a take: ``past``, ``past + stride``, ... while ``start + future <= frames``."""
    return list(range(past, frames - future + 1, stride))


def hold(past: np.ndarray, future: int) -> np.ndarray:
    return np.repeat(past[-1:], future, axis=0)


@dataclasses.dataclass
class Predictor:
    """A trained ERD or acLSTM with its angle standardization."""

    net: nn.Module
    mean: np.ndarray
    std: np.ndarray

    @torch.no_grad()
    def __call__(self, past: np.ndarray, future: int) -> np.ndarray:
        x = torch.from_numpy(((past - self.mean) / self.std).astype(np.float32))[None]
        return (rollout(self.net, x, future)[0].numpy() * self.std + self.mean).astype(np.float32)


def rollout(net: nn.Module, past: torch.Tensor, future: int) -> torch.Tensor:
    """``[B, P, V]`` standardized past -> ``[B, future, V]``: read the past, then feed back each prediction."""
    state = net.initial_state(past.shape[0], past)
    for t in range(past.shape[1]):
        pred, state = net.step(past[:, t], state)
    out = [pred]
    for _ in range(future - 1):
        pred, state = net.step(pred, state)
        out.append(pred)
    return torch.stack(out, dim=1)


# ------------------------------------------------------------------------------------------------ evaluation
def evaluate_forecast(est: Estimator, forecaster: Forecaster, seqs: list[EgoSequence], past: int = 30,
                      future: int = 90, stride: int = 30) -> dict[str, Any]:
    """Per-take and mean ``e_pose_1s`` / ``e_pose_3s`` of forecasts from PoseReg's estimate of each past."""
    keep, per_sequence, windows = metric_dofs(), {}, 0
    for s in seqs:
        starts = window_starts(s.num_frames, past, future, stride)
        if not starts:
            continue
        gt = s["qpos"][:, 7:]
        rows = []
        for start in starts:
            seen = est.states(s["flow"][start - past : start])[:, ANGLES]
            pred = forecaster(seen, future)
            rows.append({key: e_pose_horizon(pred[:, keep], gt[start : start + future, keep], sec, s.fps)
                         for key, sec in HORIZONS.items()})
        per_sequence[s.name] = {**mean_over_sequences(rows), "windows": float(len(starts))}
        windows += len(starts)
    if not per_sequence:
        raise ValueError(f"no take has the {past + future} frames a forecast window needs")
    return {"metrics": mean_over_sequences(per_sequence.values()), "per_sequence": per_sequence,
            "sequences": len(per_sequence), "windows": windows}


# ------------------------------------------------------------------------------------------------ training
class AngleWindows:
    """Random ``length``-frame windows of standardized ground-truth hinge angles."""

    def __init__(self, seqs: list[EgoSequence], length: int, mean: np.ndarray, std: np.ndarray):
        self.angles = [torch.from_numpy(((s["qpos"][:, 7:] - mean) / std).astype(np.float32))
                       for s in seqs if s.num_frames >= length]
        if not self.angles:
            raise ValueError(f"no training take has the {length} frames of a forecast window")
        self.length = length
        counts = np.array([len(a) - length + 1 for a in self.angles], dtype=float)
        self.weights = counts / counts.sum()

    def draw(self, rng: np.random.Generator, batch: int) -> torch.Tensor:
        picks = rng.choice(len(self.angles), size=batch, p=self.weights)
        starts = [int(rng.integers(0, len(self.angles[i]) - self.length + 1)) for i in picks]
        return torch.stack([self.angles[i][s : s + self.length] for i, s in zip(picks, starts, strict=True)])


def _validation_score(predictor: Predictor, seqs: list[EgoSequence], cfg: ForecastConfig) -> float:
    """Mean ``e_pose`` over the whole future (3 s by default) of the validation takes' windows, from their
    ground-truth past (no PoseReg, so the pick does not depend on the estimator)."""
    keep, scores = metric_dofs(), []
    for s in seqs:
        gt = s["qpos"][:, 7:]
        for start in window_starts(s.num_frames, cfg.past, cfg.future, cfg.stride):
            pred = predictor(gt[start - cfg.past : start], cfg.future)
            scores.append(e_pose_horizon(pred[:, keep], gt[start : start + cfg.future, keep], cfg.future / s.fps,
                                         s.fps))
    return float(np.mean(scores)) if scores else float("inf")


def train_forecaster(cfg: ForecastConfig, data: str | Path, out: str | Path, resume: bool = False,
                     progress: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Train ``cfg.model`` (erd or aclstm) on the training takes in ``data`` into ``out`` (module docstring)."""
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_seqs, val_seqs = split_train_val(load_folder(data), cfg.val_every)
    if not val_seqs:
        raise ValueError(f"{data}: too few takes to hold out every {cfg.val_every}-th for validation")
    angles = np.concatenate([s["qpos"][:, 7:] for s in train_seqs])
    mean, std = angles.mean(0), np.maximum(angles.std(0), 1e-2)  # cmu08's clavicle hinges never move
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    arch = default_arch(cfg.model, angles.shape[1], cfg)
    predictor = Predictor(build_model(cfg.model, arch), mean, std)
    optimizer = torch.optim.Adam(predictor.net.parameters(), lr=cfg.lr)
    step, seconds = 0, 0.0
    best = {"state": copy.deepcopy(predictor.net.state_dict()), "val": float("inf"), "step": 0}
    if resume and (out / CHECKPOINT).is_file():
        step, seconds, best = resume_training(out / CHECKPOINT, predictor.net, optimizer, rng)
    windows = AngleWindows(train_seqs, cfg.past + cfg.future, mean, std)
    while seconds < cfg.minutes * 60.0 and (cfg.max_steps is None or step < cfg.max_steps):
        start = time.process_time()
        count = cfg.steps_per_round if cfg.max_steps is None else min(cfg.steps_per_round, cfg.max_steps - step)
        train_loss = _round(predictor.net, optimizer, windows, rng, cfg, count)
        step += count
        predictor.net.eval()
        val = _validation_score(predictor, val_seqs, cfg)
        seconds += time.process_time() - start
        if val < best["val"]:
            best = {"state": copy.deepcopy(predictor.net.state_dict()), "val": val, "step": step}
        payload = _payload(cfg, arch, predictor, best, step, seconds)
        save_checkpoint(out / CHECKPOINT, {**payload, "state": predictor.net.state_dict(),
                                           "optimizer": optimizer.state_dict(),
                                           "rng": rng_state(rng)})
        record = {"step": step, "train_loss": train_loss, "val_e_pose_3s": val, "best_val": best["val"],
                  "seconds": seconds}
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        if progress:
            progress(record)
    return _payload(cfg, arch, predictor, best, step, seconds)


def _round(net: nn.Module, optimizer: torch.optim.Optimizer, windows: AngleWindows, rng: np.random.Generator,
           cfg: ForecastConfig, count: int) -> float:
    net.train()
    losses = []
    for _ in range(count):
        loss, _ = net.loss(windows.draw(rng, cfg.batch_size), cfg)
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
        optimizer.step()
        losses.append(loss.item())
    return float(np.mean(losses))


def _payload(cfg: ForecastConfig, arch: dict[str, Any], predictor: Predictor, best: dict[str, Any], step: int,
             seconds: float) -> dict[str, Any]:
    return {"format": FORMAT, "model": cfg.model, "arch": arch, "mean": predictor.mean.tolist(),
            "std": predictor.std.tolist(), "best_state": best["state"], "best_val": best["val"],
            "best_step": best["step"], "step": step, "seconds": seconds, "config": config_to_dict(cfg)}


def load_forecaster(run: str | Path) -> Predictor:
    """The validation-picked weights of a forecasting run directory or checkpoint."""
    path = Path(run)
    path = path / CHECKPOINT if path.is_dir() else path
    ckpt = load_checkpoint(path)
    if ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an ego forecasting checkpoint (format {ckpt.get('format')!r})")
    net = build_model(ckpt["model"], ckpt["arch"])
    net.load_state_dict(ckpt["best_state"])
    net.eval()
    return Predictor(net, np.array(ckpt["mean"], np.float32), np.array(ckpt["std"], np.float32))
