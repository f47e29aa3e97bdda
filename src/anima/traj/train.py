"""Training of both AgentFormer stages, with batched windows, atomic checkpoints and exact resume.

Stage 1 (CVAE): L = L_mse (posterior z) + max(KL(q || p), floor) + L_variety (best of k prior samples).
Stage 2 (sampler, CVAE frozen): L = w_r min_k ||Yhat^(k) - Y||^2 + w_kl max(KL(r || p), floor)
+ w_d diversity. Digest §10.1.12-13.

A run folder holds ``stage1.ckpt`` / ``stage2.ckpt`` (latest state: weights, optimizer, position in the
epoch, elapsed wall-clock), ``stage1_best.ckpt`` / ``stage2_best.ckpt`` (the state after the epoch with the
best validation minADE + minFDE, scored on the scene's ``val`` files, never its test files),
``log.jsonl`` (one line per epoch) and ``config.json``. Stage 2 trains on the best stage-1 CVAE. With
``patience`` a stage stops once validation has not improved for that many epochs. The batch order and
augmentation of step s of epoch e depend only on (seed, e, s), so a resumed run repeats exactly the steps
an uninterrupted one would have taken.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from anima.atomic import atomic_write_text
from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.config import config_from_dict, config_to_dict
from anima.errors import CheckpointError, ConfigError
from anima.memory import return_freed_memory
from anima.traj import losses
from anima.traj.batching import Batch, collate, plan_batches
from anima.traj.config import ModelConfig, TrainConfig
from anima.traj.data import SCENES, Window, load_split
from anima.traj.inference import Forecast, evaluate
from anima.traj.model import AgentFormer, TrajectorySampler, diag_gaussian_kl


@dataclass
class TrainResult:
    """Where the stage's checkpoint is, how long the stage took in total, and its last epoch's log."""

    checkpoint: Path
    elapsed_s: float
    steps: int
    last_log: dict


def _float(*tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Network outputs in float32, so that under bfloat16 autocast only the matmuls run in bfloat16."""
    return tuple(t.float() for t in tensors)


def stage1_loss(model: AgentFormer, batch: Batch, cfg: TrainConfig) -> tuple[torch.Tensor, dict]:
    """CVAE loss on one batch; returns (loss, named float terms)."""
    obs, fut, valid = batch.obs, batch.fut, batch.valid
    n = valid.shape[1]
    scale = model.cfg.traj_scale
    origin, context, mem_mask = model.encode_past(obs, valid)
    mu_p, lv_p = _float(*model.prior(context, n))
    mu_q, lv_q = _float(*model.posterior(fut, obs[:, :, -1], origin, context, valid, mem_mask))
    z_q = mu_q + torch.randn_like(mu_q) * (0.5 * lv_q).exp()
    k = cfg.variety_samples
    z_p = mu_p[None] + torch.randn((k, *mu_p.shape)) * (0.5 * lv_p).exp()[None]
    # one decoding for the posterior sample and the k prior samples: the past keys are projected once
    pred = model.decode(torch.cat([z_q[None], z_p]), obs[:, :, -1], origin, context, valid, mem_mask,
                        model.cfg.pred_len).float()
    mse = losses.reconstruction(pred[0] / scale, fut / scale, valid)
    kl = losses.kl_free_bits(diag_gaussian_kl(mu_q, lv_q, mu_p, lv_p), valid, cfg.kl_floor)
    variety = losses.best_of_k(pred[1:] / scale, fut / scale, valid)
    loss = mse + kl + variety
    return loss, {"loss": loss.item(), "mse": mse.item(), "kl": kl.item(), "variety": variety.item()}


def stage2_loss(
    model: AgentFormer, sampler: TrajectorySampler, batch: Batch, cfg: TrainConfig
) -> tuple[torch.Tensor, dict]:
    """Sampler loss on one batch with the CVAE frozen (eval mode, no parameter gradients)."""
    obs, fut, valid = batch.obs, batch.fut, batch.valid
    b, n = valid.shape
    scale = model.cfg.traj_scale
    with torch.no_grad():
        origin, context, mem_mask = model.encode_past(obs, valid)
        mu_p, lv_p = _float(*model.prior(context, n))
    pooled = context.view(b, -1, n, context.shape[-1]).mean(dim=1)
    eps = None if cfg.sampler_use_mean else torch.randn(b, sampler.z_dim)
    z, a, bias = _float(*sampler(pooled, eps))  # [K, B, N, dz]
    pred = model.decode(z, obs[:, :, -1], origin, context, valid, mem_mask, model.cfg.pred_len).float()
    recon = losses.best_of_k(pred / scale, fut / scale, valid)
    kl_maps = diag_gaussian_kl(bias, torch.log(a**2 + 1e-8), mu_p[None], lv_p[None])  # [K, B, N]
    kl = losses.sampler_kl(kl_maps, valid, cfg.sampler_kl_floor)
    div = losses.diversity(pred / scale, valid, cfg.diversity_sigma)
    loss = cfg.recon_weight * recon + cfg.sampler_kl_weight * kl + cfg.diversity_weight * div
    return loss, {"loss": loss.item(), "recon": recon.item(), "kl": kl.item(), "diversity": div.item()}


def _val_subset(windows: list[Window], count: int) -> list[Window]:
    if count <= 0 or count >= len(windows):
        return windows
    idx = np.linspace(0, len(windows) - 1, count).round().astype(int)
    return [windows[i] for i in idx]


def _check(cfg: TrainConfig) -> None:
    if cfg.scene not in SCENES:
        raise ConfigError(f"unknown scene {cfg.scene!r}; valid: {', '.join(SCENES)}")
    if cfg.stage not in (1, 2):
        raise ConfigError(f"stage must be 1 or 2, got {cfg.stage}")
    if cfg.epochs < 1 or cfg.agents_per_batch < 1:
        raise ConfigError("epochs and agents_per_batch must be positive")
    if cfg.precision not in ("float32", "bfloat16"):
        raise ConfigError(f"precision must be float32 or bfloat16, got {cfg.precision!r}")


def _build(cfg: TrainConfig, model_cfg: ModelConfig, out: Path, state: dict | None):
    """The model (and, for stage 2, the frozen stage-1 CVAE plus a fresh sampler) and what to optimize."""
    if state is not None:
        model_cfg = config_from_dict(ModelConfig, state["model_cfg"])
    if cfg.stage == 1:
        model = AgentFormer(model_cfg)
        return model_cfg, model, None, list(model.parameters())
    stage1 = out / "stage1.ckpt"
    if not stage1.exists():
        raise CheckpointError(f"{stage1}: stage 2 needs a finished stage-1 run in {out}")
    if not load_checkpoint(stage1).get("done"):
        raise CheckpointError(f"{stage1}: stage 1 has not finished (resume it first)")
    best = out / "stage1_best.ckpt"
    s1 = load_checkpoint(best if best.exists() else stage1)
    model_cfg = config_from_dict(ModelConfig, s1["model_cfg"])
    model = AgentFormer(model_cfg)
    model.load_state_dict(s1["model"])
    model.eval()
    model.requires_grad_(False)
    sampler = TrajectorySampler(model_cfg, cfg.num_samples)
    return model_cfg, model, sampler, list(sampler.parameters())


class _Run:
    """The mutable state of one training stage: networks, optimizer, position and elapsed time."""

    def __init__(self, cfg: TrainConfig, model_cfg: ModelConfig, out: Path, state: dict | None):
        self.cfg, self.out = cfg, out
        self.path = out / f"stage{cfg.stage}.ckpt"
        self.model_cfg, self.model, self.sampler, self.params = _build(cfg, model_cfg, out, state)
        self.optim = torch.optim.Adam(self.params, lr=cfg.lr)
        self.epoch, self.step_in_epoch, self.global_step, self.elapsed = 0, 0, 0, 0.0
        self.best_val, self.epochs_since_best = float("inf"), 0
        self.last_log: dict = {}
        if state is not None:
            self.model.load_state_dict(state["model"])
            if self.sampler is not None:
                self.sampler.load_state_dict(state["sampler"])
            self.optim.load_state_dict(state["optim"])
            self.epoch, self.step_in_epoch = state["epoch"], state["step_in_epoch"]
            self.global_step, self.elapsed = state["global_step"], state["elapsed_s"]
            self.best_val, self.epochs_since_best = state.get("best_val", self.best_val), state.get("since_best", 0)
            self.last_log = state.get("last_log", {})

    def budget_hit(self) -> bool:
        cfg = self.cfg
        return bool((cfg.max_steps and self.global_step >= cfg.max_steps)
                    or (cfg.time_budget_s and self.elapsed >= cfg.time_budget_s))

    def patience_out(self) -> bool:
        return bool(self.cfg.patience and self.epochs_since_best >= self.cfg.patience)

    def finished(self) -> bool:
        return self.epoch >= self.cfg.epochs or self.budget_hit() or self.patience_out()

    def track_best(self, val_score: float) -> None:
        """Keep the state of the best validation score in ``stage<N>_best.ckpt``."""
        if val_score < self.best_val:
            self.best_val, self.epochs_since_best = val_score, 0
            self.save(True, self.out / f"stage{self.cfg.stage}_best.ckpt")
        else:
            self.epochs_since_best += 1

    def result(self) -> TrainResult:
        return TrainResult(self.path, self.elapsed, self.global_step, self.last_log)

    def save(self, done: bool, path: Path | None = None) -> None:
        save_checkpoint(
            path or self.path,
            {
                "stage": self.cfg.stage,
                "model_cfg": config_to_dict(self.model_cfg),
                "train_cfg": config_to_dict(self.cfg),
                "model": self.model.state_dict(),
                "sampler": None if self.sampler is None else self.sampler.state_dict(),
                "num_samples": self.cfg.num_samples,
                "sampler_use_mean": self.cfg.sampler_use_mean,
                "optim": self.optim.state_dict(),
                "epoch": self.epoch,
                "step_in_epoch": self.step_in_epoch,
                "global_step": self.global_step,
                "elapsed_s": self.elapsed,
                "done": done,
                "best_val": self.best_val,
                "since_best": self.epochs_since_best,
                "last_log": self.last_log,
            },
        )

    def train_step(self, batch: Batch) -> dict:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.cfg.precision == "bfloat16"):
            if self.sampler is None:
                loss, terms = stage1_loss(self.model, batch, self.cfg)
            else:
                loss, terms = stage2_loss(self.model, self.sampler, batch, self.cfg)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite loss {terms} at epoch {self.epoch} step {self.step_in_epoch}")
        self.optim.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.params, 10.0)
        self.optim.step()
        return_freed_memory()  # the step's temporaries vary in size: without this, RSS grows to many GB
        return terms

    def run_epoch(self, train_w: list[Window], sizes: np.ndarray, progress: bool) -> tuple[dict, bool]:
        """Steps until the epoch ends or the budget is hit; returns (mean loss terms, budget hit)."""
        from tqdm import tqdm

        cfg = self.cfg
        plan = plan_batches(sizes, cfg.agents_per_batch, np.random.default_rng([cfg.seed, self.epoch]))
        for group in self.optim.param_groups:
            group["lr"] = cfg.lr * 0.5 ** (self.epoch // cfg.lr_decay_every)
        (self.model if self.sampler is None else self.sampler).train()
        sums: dict[str, float] = {}
        counted = 0
        bar = tqdm(total=len(plan), initial=self.step_in_epoch, leave=False, disable=not progress,
                   desc=f"stage {cfg.stage} epoch {self.epoch + 1}/{cfg.epochs}")
        stopped = False
        while self.step_in_epoch < len(plan):
            t0 = time.perf_counter()
            rng = np.random.default_rng([cfg.seed, self.epoch, self.step_in_epoch])
            torch.manual_seed(int(rng.integers(2**31)))
            batch = collate([train_w[i] for i in plan[self.step_in_epoch]], cfg.max_train_agents, rng, cfg.rotate)
            terms = self.train_step(batch)
            for key, v in terms.items():
                sums[key] = sums.get(key, 0.0) + v
            counted += 1
            self.step_in_epoch += 1
            self.global_step += 1
            self.elapsed += time.perf_counter() - t0
            bar.update(1)
            bar.set_postfix(loss=f"{terms['loss']:.3f}")
            if self.budget_hit():
                stopped = True
                break
            if self.global_step % cfg.checkpoint_every == 0:
                self.save(False)
        bar.close()
        return {key: v / max(counted, 1) for key, v in sums.items()}, stopped  # this call's steps


def train(
    cfg: TrainConfig,
    model_cfg: ModelConfig,
    out: Path,
    resume: bool = False,
    data_root: Path | None = None,
    progress: bool = True,
    windows: dict[str, list[Window]] | None = None,
) -> TrainResult:
    """Train one stage into run folder ``out``; returns its checkpoint path and timing.

    ``windows`` may hold prepared {'train', 'val'} window lists (tests); otherwise they are read from
    ``data_root`` (default: the shared data) for ``cfg.scene``. Stage 2 reads ``out/stage1_best.ckpt`` (else
    ``out/stage1.ckpt``). A stage ends at ``cfg.epochs``, ``cfg.time_budget_s`` of training time,
    ``cfg.max_steps`` or ``cfg.patience``; resuming a stage that ended continues it when the new limits allow
    more.
    """
    _check(cfg)
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / f"stage{cfg.stage}.ckpt"
    if windows is None:
        windows = {s: load_split(cfg.scene, s, data_root) for s in ("train", "val")}
    train_w = windows["train"][:: cfg.train_stride]
    val_w = _val_subset(windows["val"], cfg.val_windows)

    torch.manual_seed(cfg.seed)
    run = _Run(cfg, model_cfg, out, load_checkpoint(ckpt_path) if resume and ckpt_path.exists() else None)
    if run.finished():
        return run.result()
    atomic_write_text(
        out / "config.json",
        json.dumps({"train": config_to_dict(cfg), "model": config_to_dict(run.model_cfg)}, indent=2),
    )
    sizes = np.array([min(w.num_agents, cfg.max_train_agents) for w in train_w])
    stopped = False
    while run.epoch < cfg.epochs and not stopped:
        terms, stopped = run.run_epoch(train_w, sizes, progress)
        log = {**terms, "epoch": run.epoch + 1, "step": run.global_step, "elapsed_s": round(run.elapsed, 1)}
        run.last_log = log
        if not stopped:
            run.epoch, run.step_in_epoch = run.epoch + 1, 0
        if val_w:
            fc = Forecast(run.model, run.sampler, cfg.sampler_use_mean, seed=cfg.seed)
            score = evaluate(fc, val_w, k=cfg.num_samples)
            log.update(val_ade=round(score.ade, 4), val_fde=round(score.fde, 4))
            run.track_best(score.ade + score.fde)
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(log) + "\n")
        if progress:
            print(json.dumps(log), flush=True)
        stopped = stopped or run.patience_out()
        run.save(run.epoch >= cfg.epochs or stopped)
    return run.result()


def export_pretrained(run_ckpt: Path, dest: Path) -> Path:
    """Copy only what inference needs (configs, weights, sampler) from a run checkpoint to ``dest``."""
    state = load_checkpoint(run_ckpt)
    slim = {key: state[key] for key in ("model_cfg", "model", "sampler", "num_samples", "sampler_use_mean")}
    # float16 storage halves the shipped size; load_state_dict casts back to float32
    slim["model"] = {k: v.half() if v.is_floating_point() else v for k, v in slim["model"].items()}
    if slim["sampler"] is not None:
        slim["sampler"] = {k: v.half() if v.is_floating_point() else v for k, v in slim["sampler"].items()}
    slim["trained"] = {
        "stage": state["stage"],
        "elapsed_s": state["elapsed_s"],
        "global_step": state["global_step"],
        "train_cfg": state["train_cfg"],
        "last_log": state.get("last_log", {}),
    }
    save_checkpoint(dest, slim)
    return dest
