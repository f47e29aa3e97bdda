"""Configs of the AgentFormer model and its two training stages.

The thesis sizes (d_model 256, FFN 512, 8 heads, MLPs (512, 256), 100 + 50 epochs) need days on this 2-core
CPU (``../shared/spec/ANCHORS.md``); the defaults here are a smaller model and a shorter schedule chosen
to train a scene in minutes. Every deviation is a field, so the thesis sizes are one YAML file away.
"""

from __future__ import annotations

from dataclasses import dataclass

from anima.config import option


@dataclass(frozen=True)
class ModelConfig:
    """Network sizes. Thesis values in brackets."""

    d_model: int = option(64, "width of every attention layer and of the time code [thesis 256]")
    num_heads: int = option(4, "attention heads [8]")
    ff_dim: int = option(128, "feed-forward hidden width [512]")
    num_layers: int = option(2, "layers in each encoder/decoder stack [2]")
    dropout: float = option(0.1, "dropout everywhere [0.1]")
    z_dim: int = option(32, "per-agent latent size [32]")
    mlp_hidden: tuple[int, ...] = option((128, 64), "hidden widths of the posterior/output/sampler MLPs [(512, 256)]")
    agent_aware: bool = option(True, "agent-aware attention; False = plain attention (the ablation)")
    traj_scale: float = option(2.0, "positions are divided by this (meters) [C: 2 for ETH/UCY]")
    obs_len: int = option(8, "observed frames, the last is the current one")
    pred_len: int = option(12, "predicted frames")


@dataclass(frozen=True)
class TrainConfig:
    """One training stage: 1 = CVAE, 2 = trajectory sampler on the frozen CVAE."""

    scene: str = option("eth", "left-out scene: eth, hotel, univ, zara1 or zara2")
    stage: int = option(1, "1 = CVAE, 2 = DLow-style sampler (needs a stage-1 checkpoint in the run folder)")
    epochs: int = option(8, "passes over the training windows [thesis 100 (CVAE), 50 (sampler)]")
    lr: float = option(1e-3, "Adam learning rate [1e-4]")
    lr_decay_every: int = option(3, "halve the learning rate every this many epochs [10 (CVAE), 5 (sampler)]")
    agents_per_batch: int = option(256, "padded agent slots per step (scenes x max agents); many scenes per step")
    max_train_agents: int = option(32, "agents kept per training window (random subset) [C: 32]")
    variety_samples: int = option(20, "prior samples for the variety loss [C: 20]")
    num_samples: int = option(20, "K: samples the stage-2 sampler produces [20]")
    rotate: bool = option(True, "random scene rotation in [0, 2 pi) for augmentation")
    kl_floor: float = option(2.0, "stage 1: free-bits floor on the per-agent KL [C: clamp_min 2]")
    sampler_kl_weight: float = option(0.1, "stage 2: weight of KL(r || prior) [C: 0.1]")
    sampler_kl_floor: float = option(10.0, "stage 2: free-bits floor on that KL [C: 10]")
    diversity_weight: float = option(20.0, "stage 2: weight of the diversity term [C: 20]")
    diversity_sigma: float = option(10.0, "stage 2: sigma_d in exp(-d^2 / sigma_d) [C: 10]")
    recon_weight: float = option(5.0, "stage 2: weight of the best-of-K reconstruction [C: 5]")
    sampler_use_mean: bool = option(True, "stage 2: z = b, no eps noise [C: train_w_mean]")
    train_stride: int = option(3, "use every n-th training window (consecutive windows overlap by 19 of 20 frames)")
    time_budget_s: float = option(0.0, "stop the stage after this much training wall-clock (0 = no limit)")
    checkpoint_every: int = option(100, "steps between checkpoints (also written at each epoch end)")
    val_windows: int = option(100, "validation windows scored after each epoch (0 = skip)")
    patience: int = option(0, "stop the stage after this many epochs without a better validation score (0 = off)")
    max_steps: int = option(0, "stop after this many steps in total (0 = no limit); for smoke tests")
    seed: int = option(0, "seed of the batch order, augmentation and initialization")
    threads: int = option(1, "torch CPU threads")
    precision: str = option("float32", "matmuls of the training steps: float32, or bfloat16 (CPU autocast, ~1.7x "
                            "faster where the CPU has AMX/AVX512-BF16; losses, weights and validation stay float32)")
