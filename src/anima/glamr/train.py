"""``anima glamr train``: the motion infiller, the ConvAE baseline and both trajectory predictors.

One run trains four networks one after the other on the ground truth of the training sequences (made by
``anima glamr make-data`` from the train split), each for its share of ``cfg.minutes`` of
CPU time (:data:`anima.glamr.config.MODEL_SHARES`; process CPU time, so a busy machine does not shrink the
budget). Every ``cfg.steps_per_round`` steps it measures a validation loss
on clips held out of the training folder (every ``cfg.val_every``-th clip by name; the test split is never
read), keeps the best weights so far, and writes ``RUN/<model>.pt`` atomically (weights, best weights,
optimizer, RNG states, step, seconds), so ``resume`` continues exactly. ``RUN/log.jsonl`` gets one line per
round.

Checkpoint payload: ``format`` "anima.glamr/1", ``model``, ``arch``, ``best_state`` (used for inference),
``stats`` (hinge-angle mean/std), ``best_val``, ``step``, ``seconds``, ``config``; run checkpoints also hold
``state``, ``optimizer``, ``rng``.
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

from anima.checkpoint import load_checkpoint, restore_rng_state, rng_state, save_checkpoint
from anima.config import config_to_dict
from anima.glamr.benchmark import Sequence, load_split
from anima.glamr.config import MODEL_SHARES, TrainConfig
from anima.glamr.geometry import global_to_ego, matrix_to_6d, to_heading_frame
from anima.glamr.infill import (
    ConvAE,
    ConvAEArch,
    InfillerArch,
    InfillerCVAE,
    WindowSpec,
    gaussian_kl_between,
    random_window_mask,
)
from anima.glamr.trajectory import TrajArch, TrajectoryCVAE, trajectory_loss
from anima.motion.rotations import quat_to_matrix

FORMAT = "anima.glamr/1"
VAL_BATCHES = 4
Progress = Callable[[dict[str, Any]], None]


# ------------------------------------------------------------------------------------------------ data
@dataclasses.dataclass(frozen=True)
class PoseStats:
    """Per-DoF mean and std of the training hinge angles (the networks see ``(angles - mean) / std``)."""

    mean: np.ndarray
    std: np.ndarray

    def normalize(self, angles: np.ndarray) -> np.ndarray:
        return ((angles - self.mean) / self.std).astype(np.float32)

    def denormalize(self, x: np.ndarray) -> np.ndarray:
        return x * self.std + self.mean

    @classmethod
    def of(cls, seqs: list[Sequence]) -> PoseStats:
        allp = np.concatenate([s["gt_angles"] for s in seqs])
        return cls(allp.mean(0), np.maximum(allp.std(0), np.deg2rad(5.0)))  # near-constant DoFs: no blow-up


def split_train_val(seqs: list[Sequence], every: int) -> tuple[list[Sequence], list[Sequence]]:
    """Every ``every``-th sequence by name (index ``every - 1``, ``2 every - 1``, ...) goes to validation."""
    ordered = sorted(seqs, key=lambda s: s.name)
    val = [s for i, s in enumerate(ordered) if i % every == every - 1]
    return [s for i, s in enumerate(ordered) if i % every != every - 1], val


class WindowSampler:
    """Random windows of ground-truth clips, ``length`` frames or, per draw, any length up to ``max_length``
    (clips shorter than the window are not used)."""

    def __init__(self, seqs: list[Sequence], length: int, stats: PoseStats, max_length: int | None = None):
        self.seqs = [s for s in seqs if s.num_frames >= length]
        if not self.seqs:
            raise ValueError(f"no training clip has {length} frames")
        self.length, self.max_length = length, max_length or length
        self.angles = [stats.normalize(s["gt_angles"]) for s in self.seqs]
        self.frames = np.array([s.num_frames for s in self.seqs])

    def draw(self, rng: np.random.Generator, batch: int) -> list[tuple[int, int, int]]:
        """``batch`` (sequence index, start frame, length) triples of one length drawn uniformly from
        ``[length, max_length]``, clips weighted by their number of windows of that length."""
        fixed = self.max_length == self.length  # no draw then: the random stream of fixed-length runs is kept
        length = self.length if fixed else int(rng.integers(self.length, self.max_length + 1))
        length = min(length, int(self.frames.max()))  # at most the longest clip
        windows = np.maximum(self.frames - length + 1, 0).astype(float)
        picks = rng.choice(len(self.seqs), size=batch, p=windows / windows.sum())
        return [(int(i), int(rng.integers(0, self.frames[i] - length + 1)), length) for i in picks]

    def poses(self, picks: list[tuple[int, int, int]]) -> torch.Tensor:
        return torch.from_numpy(np.stack([self.angles[i][s : s + n] for i, s, n in picks]))

    def paths(self, picks: list[tuple[int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """Root positions ``[B, L, 3]``, quaternions ``[B, L, 4]`` of each window in its first-frame heading frame."""
        out = [to_heading_frame(self.seqs[i]["gt_root_pos"][s : s + n].astype(np.float64),
                                self.seqs[i]["gt_root_quat"][s : s + n].astype(np.float64))
               for i, s, n in picks]
        return np.stack([p for p, _ in out]), np.stack([q for _, q in out])


# ------------------------------------------------------------------------------------------------ tasks
class Task:
    """One network to train: ``module``, ``batch(rng)`` and ``loss(batch) -> (loss, terms)``, ``val_loss(batch)``."""

    name: str
    module: torch.nn.Module
    lr: float

    def batch(self, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    def loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        raise NotImplementedError

    def val_loss(self, batch: dict[str, torch.Tensor]) -> float:
        raise NotImplementedError


class InfillTask(Task):
    """The CVAE infiller (``cvae=True``) or the ConvAE; windows of ``h`` frames with a hidden span."""

    def __init__(self, cfg: TrainConfig, sampler: WindowSampler, stats: PoseStats, cvae: bool):
        self.cfg, self.sampler, self.spec, self.cvae = cfg, sampler, WindowSpec(), cvae
        dim = len(stats.mean)
        self.name = "infiller" if cvae else "convae"
        self.arch = (InfillerArch(dim, d_model=cfg.d_model, nz=cfg.nz, residual=cfg.infill_residual) if cvae
                     else ConvAEArch(dim))
        self.module = InfillerCVAE(self.arch) if cvae else ConvAE(self.arch)
        self.lr = cfg.lr_infiller
        self.noise = float(np.deg2rad(cfg.pose_noise_deg))
        self.std = torch.from_numpy(stats.std.astype(np.float32))

    def batch(self, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        picks = self.sampler.draw(rng, self.cfg.batch_size)
        target = self.sampler.poses(picks)
        lo, hi = self.cfg.hidden_frames
        visible = torch.from_numpy(random_window_mask(rng, len(picks), self.spec, (lo, hi)))
        noise = torch.from_numpy(rng.normal(0.0, self.noise, target.shape).astype(np.float32)) / self.std
        return {"target": target, "poses": target + noise, "visible": visible}

    def loss(self, batch):
        b = batch["target"].shape[0]
        if not self.cvae:
            recon = self.module(batch["poses"], batch["visible"])
            mse = (recon - batch["target"]).pow(2).sum() / b
            return mse, {"mse": mse.item()}
        recon, post, prior = self.module(batch["poses"], batch["visible"], batch["target"])
        mse = (recon - batch["target"]).pow(2).sum() / b
        kl = gaussian_kl_between(*post, *prior).sum() / b
        return mse + self.cfg.w_kl * kl, {"mse": mse.item(), "kl": kl.item()}

    def val_loss(self, batch) -> float:
        """Squared error per hidden frame (normalized units) of the prior-mean infill."""
        if self.cvae:
            recon = self.module.sample(batch["poses"], batch["visible"], mean=True)
        else:
            recon = self.module(batch["poses"], batch["visible"])
        hidden = ~batch["visible"]
        return float((recon - batch["target"]).pow(2).sum(-1)[hidden].mean())


class TrajTask(Task):
    """A trajectory predictor (``output`` "ego" or "global") on windows of ``cfg.traj_frames`` (a range) frames."""

    def __init__(self, cfg: TrainConfig, sampler: WindowSampler, stats: PoseStats, output: str):
        self.cfg, self.sampler, self.output = cfg, sampler, output
        self.name = f"traj_{output}"
        self.arch = TrajArch(len(stats.mean), output=output, hidden=cfg.hidden, nz=cfg.nz)
        self.module = TrajectoryCVAE(self.arch)
        self.lr = cfg.lr_traj
        self.noise = float(np.deg2rad(cfg.pose_noise_deg))
        self.std = torch.from_numpy(stats.std.astype(np.float32))

    def batch(self, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        picks = self.sampler.draw(rng, self.cfg.batch_size)
        poses = self.sampler.poses(picks)
        poses = poses + torch.from_numpy(rng.normal(0.0, self.noise, poses.shape).astype(np.float32)) / self.std
        pos, quat = self.sampler.paths(picks)
        return {"poses": poses, **trajectory_targets(pos, quat, self.output)}

    def loss(self, batch):
        pred, post, prior = self.module(batch["poses"], batch["target"])
        return trajectory_loss(pred, batch["target"], self.output, batch["pos"], batch["rot"], post, prior,
                               self.cfg.w_kl, self.cfg.w_dphi)

    def val_loss(self, batch) -> float:
        """Mean squared root-position error (m^2) after EgoToGlobal of the prior-mean trajectory."""
        from anima.glamr.trajectory import to_world

        pos, _ = to_world(self.module.sample(batch["poses"], mean=True), self.output)
        return float((pos - batch["pos"]).pow(2).sum(-1).mean())


def trajectory_targets(pos: np.ndarray, quat: np.ndarray, output: str) -> dict[str, torch.Tensor]:
    """Targets of a trajectory predictor from root paths ``[B, T, 3]``, ``[B, T, 4]`` (first-frame heading frame)."""
    rot = quat_to_matrix(quat)
    if output == "ego":
        target = np.stack([global_to_ego(p, q) for p, q in zip(pos, quat, strict=True)])
    else:
        target = np.concatenate([pos, matrix_to_6d(rot)], axis=-1)
    as_t = lambda x: torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))  # noqa: E731
    return {"target": as_t(target), "pos": as_t(pos), "rot": as_t(rot)}


def build_tasks(cfg: TrainConfig, train: list[Sequence], stats: PoseStats) -> list[Task]:
    infill = WindowSampler(train, WindowSpec().length, stats)
    lo, hi = cfg.traj_frames
    traj = WindowSampler(train, lo, stats, max_length=hi)
    tasks = {"infiller": InfillTask(cfg, infill, stats, cvae=True), "convae": InfillTask(cfg, infill, stats, False),
             "traj_ego": TrajTask(cfg, traj, stats, "ego"), "traj_global": TrajTask(cfg, traj, stats, "global")}
    return [tasks[name] for name in MODEL_SHARES]


# ------------------------------------------------------------------------------------------------ loop
def _val_batches(task: Task, seed: int) -> list[dict[str, torch.Tensor]]:
    rng = np.random.default_rng([seed, 7])
    return [task.batch(rng) for _ in range(VAL_BATCHES)]


def _validate(task: Task, batches: list[dict[str, torch.Tensor]]) -> float:
    task.module.eval()
    with torch.no_grad():
        value = float(np.mean([task.val_loss(b) for b in batches]))
    task.module.train()
    return value


def train_task(task: Task, cfg: TrainConfig, out_dir: Path, budget_s: float, resume: bool, stats: PoseStats,
               val: list[dict[str, torch.Tensor]], progress: Progress | None) -> dict[str, Any]:
    """Train one network for ``budget_s`` seconds of training time (round granularity); returns its payload."""
    path = out_dir / f"{task.name}.pt"
    opt = torch.optim.Adam(task.module.parameters(), lr=task.lr)
    rng = np.random.default_rng([cfg.seed, list(MODEL_SHARES).index(task.name)])
    torch.manual_seed(cfg.seed)
    step, seconds, best_val, best_state = 0, 0.0, float("inf"), copy.deepcopy(task.module.state_dict())
    if resume and path.is_file():
        ck = load_checkpoint(path)
        task.module.load_state_dict(ck["state"])
        opt.load_state_dict(ck["optimizer"])
        restore_rng_state(rng, ck["rng"])
        step, seconds, best_val, best_state = ck["step"], ck["seconds"], ck["best_val"], ck["best_state"]
    payload: dict[str, Any] = {}

    def more() -> bool:
        return seconds < budget_s and (cfg.max_steps is None or step < cfg.max_steps)

    while more() or not payload:
        if more():
            start = time.process_time()  # CPU seconds: the budget is compute, whatever else shares the machine
            terms: dict[str, float] = {}
            for _ in range(cfg.steps_per_round):
                loss, terms = task.loss(task.batch(rng))
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(task.module.parameters(), cfg.grad_clip)
                opt.step()
            step += cfg.steps_per_round
            seconds += time.process_time() - start
            val_loss = _validate(task, val)
            if val_loss < best_val:
                best_val, best_state = val_loss, copy.deepcopy(task.module.state_dict())
            record = {"model": task.name, "step": step, "seconds": round(seconds, 1), "val": val_loss, **terms}
            with open(out_dir / "log.jsonl", "a") as log:
                log.write(json.dumps(record) + "\n")
            if progress:
                progress(record)
        payload = {
            "format": FORMAT, "model": task.name, "arch": dataclasses.asdict(task.arch), "best_state": best_state,
            "stats": {"mean": stats.mean, "std": stats.std}, "best_val": best_val, "step": step,
            "seconds": seconds, "config": config_to_dict(cfg), "state": task.module.state_dict(),
            "optimizer": opt.state_dict(), "rng": rng_state(rng),
        }
        save_checkpoint(path, payload)
    return payload


def train(cfg: TrainConfig, data_dir: str | Path, out_dir: str | Path, resume: bool = False,
          progress: Progress | None = None, only: tuple[str, ...] = ()) -> dict[str, dict[str, Any]]:
    """Train the networks of :data:`MODEL_SHARES` (or only those named in ``only``); returns their payloads."""
    from anima.atomic import atomic_write_text

    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "config.json", json.dumps(config_to_dict(cfg), indent=1))
    train_seqs, val_seqs = split_train_val(load_split(data_dir), cfg.val_every)
    stats = PoseStats.of(train_seqs)
    val_stats_seqs = val_seqs or train_seqs[:1]
    payloads = {}
    torch.manual_seed(cfg.seed)  # the initial weights depend on the seed only
    tasks = build_tasks(cfg, train_seqs, stats)
    for task, val_task in zip(tasks, build_tasks(cfg, val_stats_seqs, stats), strict=True):
        if only and task.name not in only:
            continue
        budget = 60.0 * cfg.minutes * MODEL_SHARES[task.name]
        payloads[task.name] = train_task(task, cfg, out_dir, budget, resume, stats,
                                         _val_batches(val_task, cfg.seed), progress)
    return payloads
