"""Training loops for the CVAE, DSF and DLow, with per-epoch atomic checkpoints and ``resume``.

``train(cfg, out_dir, resume, progress)`` runs ``cfg.epochs`` epochs of ``cfg.windows_per_epoch`` contexts
each, saving ``out_dir/checkpoint.pt`` after every epoch (model, optimizer, RNG states, epoch, accumulated
training seconds) and appending one JSON line per epoch to ``out_dir/log.jsonl``. A killed run continues
from its last finished epoch with ``resume=True``; the learning rate is constant for the first
``lr_const_frac`` of the epochs, then decays linearly to 0.
Every ``cfg.val_every`` epochs (and after the last) the model is scored on ``cfg.val_windows`` windows of the
validation split carved out of the training data (never the test split): the training objective
(``val_loss``), APD/ADE/FDE/MMADE/MMFDE at ``num_samples`` samples, and for the CVAE the posterior KL and
active latent dimensions, for DSF/DLow how much the codes move with the context. ``out_dir/best.pt`` keeps
the weights of the lowest ``val_loss``; that checkpoint is the run's model (:func:`resolve_checkpoint`).
DSF and DLow train on top of a frozen CVAE (``cfg.cvae``: a run dir or checkpoint; default the shipped one).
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
from anima.forecast.config import TrainConfig
from anima.forecast.cvae import CVAEArch, MotionCVAE
from anima.forecast.data import MotionData, load_dataset
from anima.forecast.dlow import DLowArch, DLowQNet, dlow_latents
from anima.forecast.dsf import DSFArch, DSFNet
from anima.forecast.evaluate import context_spread, evaluate_windows, posterior_usage
from anima.forecast.losses import (
    cvae_loss,
    diversity_energy,
    dlow_kl,
    dpp_diversity_loss,
    dpp_kernel,
    quality_radius,
    recon_energy,
)
from anima.forecast.models import FORMAT, Forecaster, arch_dict, build_cvae, check_payload, resolve_checkpoint

Progress = Callable[[dict[str, Any]], None]


@dataclasses.dataclass
class TrainResult:
    out_dir: Path
    checkpoint: Path
    epochs_done: int
    train_seconds: float
    last: dict[str, float]


def default_cvae_path(dataset: str) -> Path:
    from anima.paths import PRETRAINED

    return PRETRAINED / "forecast" / f"{dataset}_cvae.pt"


def lr_at(cfg: TrainConfig, epoch: int) -> float:
    """Constant for ``lr_const_frac * epochs`` epochs, then linear decay reaching 0 after the last epoch."""
    const = round(cfg.lr_const_frac * cfg.epochs)
    if epoch < const:
        return cfg.lr
    return cfg.lr * (cfg.epochs - epoch) / max(1, cfg.epochs - const)


class _Task:
    """The model-specific part of training: the trainable module and one optimization step."""

    def __init__(self, cfg: TrainConfig, data: MotionData):
        self.cfg, self.data, self.spec = cfg, data, data.spec
        self.cvae: MotionCVAE
        self.net: torch.nn.Module
        self.extra: dict[str, float] = {}
        self.cvae_source: str | None = None
        if cfg.model == "cvae":
            arch = CVAEArch(self.spec.pose_dim, cfg.nz, cfg.hidden, dec_mlp=tuple(cfg.dec_mlp), residual=cfg.residual)
            self.cvae = MotionCVAE(arch)
            self.net = self.cvae
            return
        src = resolve_checkpoint(cfg.cvae) if cfg.cvae else default_cvae_path(cfg.dataset)
        payload = check_payload(load_checkpoint(src), src)
        if payload["model"] != "cvae" or payload["dataset"] != cfg.dataset:
            raise ConfigError(
                f"{src}: need a {cfg.dataset} cvae checkpoint, got {payload['dataset']} {payload['model']}"
            )
        self.cvae_source = str(src)
        self.cvae = build_cvae(payload)
        for p in self.cvae.parameters():
            p.requires_grad_(False)
        nz = self.cvae.nz
        if cfg.model == "dlow":
            self.net = DLowQNet(
                DLowArch(self.spec.pose_dim, nz, cfg.num_samples, cfg.hidden, tuple(cfg.sampler_mlp)), cfg.seed
            )
        else:
            arch = DSFArch(self.spec.pose_dim, nz, cfg.num_samples, cfg.hidden, tuple(cfg.sampler_mlp))
            self.net = DSFNet(arch, cfg.seed)
            self.extra = {"radius": quality_radius(nz, cfg.dpp_rho), "dpp_scale": cfg.dpp_scale}

    def loss(self, batch: torch.Tensor, noise: torch.Generator | None = None) -> tuple[torch.Tensor, dict[str, float]]:
        """The training objective on ``batch``; with a ``noise`` generator (validation) the CVAE decodes its
        posterior mean and DLow draws eps from ``noise``, leaving the training RNG untouched."""
        cfg, t_his, t_pred = self.cfg, self.spec.t_his, self.spec.t_pred
        past, future = batch[:, :t_his], batch[:, t_his:]
        if cfg.model == "cvae":
            if noise is None:
                recon, mu, logvar = self.cvae(past, future)
            else:
                h_x = self.cvae.encode_past(past)
                mu, logvar = self.cvae.posterior(h_x, future)
                recon = self.cvae.decode(h_x, mu, past[:, -1], future.shape[1])
            return cvae_loss(recon, future, past[:, -1], mu, logvar, cfg.beta_vae, cfg.lambda_v)
        if cfg.model == "dlow":
            a, b = self.net(past)
            z = dlow_latents(a, b, torch.randn(past.shape[0], self.cvae.nz, generator=noise))
            x = self.cvae.decode_many(past, z, t_pred)
            kl, e_d, e_r = dlow_kl(a, b), diversity_energy(x, cfg.sigma_d), recon_energy(x, future)
            loss = cfg.beta * kl + cfg.lambda_d * e_d + cfg.lambda_r * e_r
            return loss, {"kl": kl.item(), "e_d": e_d.item(), "e_r": e_r.item()}
        z = self.net(past)
        x = self.cvae.decode_many(past, z, t_pred)
        kernel = dpp_kernel(x, z, cfg.dpp_scale, self.extra["radius"], 1.0)
        loss = dpp_diversity_loss(kernel)
        return loss.float(), {"cardinality": -loss.item()}

    def payload(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "format": FORMAT,
            "model": self.cfg.model,
            "dataset": self.cfg.dataset,
            "spec": dataclasses.asdict(self.spec),
            "cvae_arch": arch_dict(self.cvae.arch),
            "cvae_state": self.cvae.state_dict(),
            "config": config_to_dict(self.cfg),
            "extra": self.extra,
            "cvae_source": self.cvae_source,
        }
        if self.cfg.model != "cvae":
            out["arch"] = arch_dict(self.net.arch)
            out["state"] = self.net.state_dict()
        return out

    @torch.no_grad()
    def validate(self, windows: np.ndarray) -> dict[str, float]:
        """The ``val_*`` scores of the module docstring on ``windows [N, t_total, V]`` (fixed noise, seed 0)."""
        was_training = self.net.training
        self.net.eval()
        loss, _ = self.loss(torch.from_numpy(windows), noise=torch.Generator().manual_seed(0))
        self.net.train(was_training)
        with torch.random.fork_rng(devices=[]):  # building the modules draws init weights: keep resume exact
            fc = Forecaster(self.payload())
        out = {"val_loss": loss.item()}
        out |= {f"val_{k}": v for k, v in evaluate_windows(fc, windows, self.cfg.num_samples).metrics.items()}
        if self.cfg.model == "cvae":
            out |= {f"val_{k}": v for k, v in posterior_usage(self.cvae, windows, self.spec.t_his).items()}
        else:
            out |= {f"val_codes_{k}": v for k, v in context_spread(fc, windows[:, : self.spec.t_his]).items()}
        return out


def validation_subset(windows: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` windows spread evenly over ``windows`` (all of them when there are fewer)."""
    if len(windows) <= count:
        return windows
    return windows[np.linspace(0, len(windows) - 1, count).round().astype(int)]


def train(
    cfg: TrainConfig,
    out_dir: str | Path,
    resume: bool = False,
    progress: Progress | None = None,
    data: MotionData | None = None,
) -> TrainResult:
    """Train ``cfg.model`` on ``cfg.dataset`` into ``out_dir`` (see the module docstring)."""
    cfg = cfg.resolved()
    out_dir = Path(out_dir)
    ckpt_path = out_dir / "checkpoint.pt"
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = data if data is not None else load_dataset(cfg.dataset)
    task = _Task(cfg, data)
    params = [p for p in task.net.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=cfg.lr)
    epoch, seconds, last, best = 0, 0.0, {}, float("inf")
    if resume:
        if not ckpt_path.is_file():
            raise FileNotFoundError(f"{ckpt_path}: nothing to resume")
        state = check_payload(load_checkpoint(ckpt_path), ckpt_path)
        saved = state["config"]
        if saved["model"] != cfg.model or saved["dataset"] != cfg.dataset:
            raise ConfigError(f"{ckpt_path} holds a {saved['dataset']} {saved['model']} run")
        task.cvae.load_state_dict(state["cvae_state"])
        if cfg.model != "cvae":
            task.net.load_state_dict(state["state"])
        opt.load_state_dict(state["optimizer"])
        restore_rng_state(rng, state["rng"])
        epoch, seconds, last = state["epoch"], state["train_seconds"], state.get("last", {})
        best = state.get("best_val_loss", best)
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out_dir / "config.json", json.dumps(config_to_dict(cfg), indent=2))
    steps = max(1, cfg.windows_per_epoch // cfg.batch_size)
    val_windows = validation_subset(data.val_windows, cfg.val_windows)
    task.net.train()
    while epoch < cfg.epochs:
        if cfg.max_minutes is not None and seconds >= 60 * cfg.max_minutes:
            break
        for group in opt.param_groups:
            group["lr"] = lr_at(cfg, epoch)
        start = time.perf_counter()
        sums: dict[str, float] = {}
        for _ in range(steps):
            batch = torch.from_numpy(data.sample_train(cfg.batch_size, rng))
            loss, terms = task.loss(batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            terms["loss"] = loss.item()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + v
        seconds += time.perf_counter() - start
        epoch += 1
        last = {k: v / steps for k, v in sums.items()}
        stopping = epoch == cfg.epochs or (cfg.max_minutes is not None and seconds >= 60 * cfg.max_minutes)
        val = task.validate(val_windows) if len(val_windows) and (epoch % cfg.val_every == 0 or stopping) else {}
        summary = {"epoch": epoch, "train_seconds": seconds, "last": last, "val": val}
        if val and val["val_loss"] < best:
            best = val["val_loss"]
            save_checkpoint(out_dir / "best.pt", {**task.payload(), **summary})
        save_checkpoint(
            ckpt_path,
            {**task.payload(), **summary, "optimizer": opt.state_dict(), "rng": rng_state(rng), "best_val_loss": best},
        )
        record = {"epoch": epoch, "train_seconds": round(seconds, 2), "lr": lr_at(cfg, epoch - 1), **last, **val}
        with open(out_dir / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        if progress:
            progress(record)
    return TrainResult(out_dir, ckpt_path, epoch, seconds, last)
