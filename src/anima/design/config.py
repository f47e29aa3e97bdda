"""``DesignConfig``: every knob of a Transform2Act / baseline run (flags via ``anima.config``).

Defaults follow the digest (thesis code values, §3.2): gamma 0.995, GAE lambda 0.95, PPO clip 0.2, Adam
policy lr 5e-5 / value lr 3e-4, minibatch 2048, 10 epochs, batch 50,000 steps, N_s 5, N_z 1, GraphConv
[64, 64, 64], JSMLP [128, 128], value MLP [512, 256], initial log-stds control 0 / attribute -2.3, max body
depth 4, 1000-step episodes. Short CPU runs override the batch, epochs and lrs (``experiments/design_compare.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from anima.config import option
from anima.errors import ConfigError

METHODS = ("transform2act", "no-gnn", "random-search")



@dataclass(frozen=True)
class DesignConfig:
    """A design-optimisation run."""

    env: str = option("locomotion-2d", "design env: locomotion-2d, locomotion-3d, swimmer, gap-crosser or "
                      "a custom module:function returning an EnvSpec")
    method: str = option("transform2act", "transform2act, no-gnn (ablation) or random-search (baseline)")
    seed: int = option(0, "seed for init, sampling, resets and random designs")
    iterations: int = option(100, "PPO iterations in total (random-search: split over the population)")
    minutes: float = option(0.0, "wall-clock budget in minutes summed over resumes (0 = none)")
    # episode
    skeleton_steps: int = option(5, "N_s: skeleton-transform steps per episode")
    attribute_steps: int = option(1, "N_z: attribute-transform steps per episode")
    max_exec_steps: int = option(0, "execution steps per episode (0 = the env's own: 1000, i.e. 20 s at 50 Hz)")
    # PPO
    steps_per_iteration: int = option(50_000, "env steps per PPO iteration (all stages)")
    num_workers: int = option(0, "rollout processes (0 = one per core, 1 = in-process)")
    backend: str = option("process", "rollout workers: process (this machine) or ray (Ray actors, anima[ray])")
    address: str = option("", "Ray cluster address for --backend ray (empty: start a local Ray instance)")
    envs_per_worker: int = option(16, "envs stepped together per worker (batched GNN forward)")
    gamma: float = option(0.995, "discount factor")
    gae_lambda: float = option(0.95, "GAE lambda")
    epochs: int = option(10, "PPO epochs per iteration")
    minibatch_size: int = option(2048, "samples per gradient step")
    policy_lr: float = option(5e-5, "Adam lr of the three sub-policies")
    value_lr: float = option(3e-4, "Adam lr of the value GNN")
    clip: float = option(0.2, "PPO ratio clip")
    max_grad_norm: float = option(0.5, "gradient-norm clip per parameter group (0 = off)")
    # networks
    gnn: tuple[int, ...] = option((64, 64, 64), "GraphConv widths (input layer to the first width)")
    jsmlp: tuple[int, ...] = option((128, 128), "shared tanh layers before each joint-specialised output")
    value_hidden: tuple[int, ...] = option((512, 256), "value MLP after the GNN readout")
    control_log_std: float = option(0.0, "initial log-std of motor controls (learned)")
    attr_log_std: float = option(-2.3, "initial log-std of attribute changes (learned)")
    # random graph search
    population: int = option(16, "random-search: random designs, each with its own PPO controller (NGE: 16+)")
    # evaluation during training
    eval_every: int = option(5, "evaluate the current design every N iterations (and at the end): eval.csv")
    eval_episodes: int = option(2, "episodes per periodic evaluation, with mean and with sampled controls")
    # compute
    torch_threads: int = option(1, "torch threads for the update (1 on shared cores)")
    checkpoint_every: int = option(5, "checkpoint every N iterations (and at the end)")

    def __post_init__(self) -> None:
        from anima.design.envs import env_names, get_spec

        if ":" in self.env:
            get_spec(self.env)  # a custom env must import (ConfigError naming it otherwise)
        checks = [
            (self.env in env_names() or ":" in self.env,
             f"env must be one of {env_names()} or a custom module:function (got {self.env!r})"),
            (self.method in METHODS, f"method must be one of {list(METHODS)} (got {self.method!r})"),
            (self.iterations >= 0 and self.minutes >= 0, "iterations and minutes must be >= 0"),
            (self.skeleton_steps >= 0 and self.attribute_steps >= 0, "transform steps must be >= 0"),
            (self.max_exec_steps >= 0, "max_exec_steps must be >= 0"),
            (self.steps_per_iteration > 0, "steps_per_iteration must be > 0"),
            (self.population >= 1, "population must be >= 1"),
            (self.eval_every >= 1 and self.eval_episodes >= 1, "eval_every and eval_episodes must be >= 1"),
            (len(self.gnn) > 0 and all(w > 0 for w in self.gnn), "gnn widths must be positive"),
            (len(self.jsmlp) > 0 and all(w > 0 for w in self.jsmlp), "jsmlp widths must be positive"),
            (len(self.value_hidden) > 0, "value_hidden must be non-empty"),
        ]
        bad = [msg for ok, msg in checks if not ok]
        if bad:
            raise ConfigError("DesignConfig: " + "; ".join(bad))

    def ppo_config(self, iterations: int | None = None, minutes: float | None = None, seed: int | None = None):
        """The shared PPO settings (``anima.rl.PPOConfig``) of this run."""
        from anima.rl import PPOConfig

        return PPOConfig(
            iterations=self.iterations if iterations is None else iterations,
            minutes=self.minutes if minutes is None else minutes,
            seed=self.seed if seed is None else seed,
            steps_per_iteration=self.steps_per_iteration,
            num_workers=self.num_workers,
            backend=self.backend,
            address=self.address,
            envs_per_worker=self.envs_per_worker,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            epochs=self.epochs,
            minibatch_size=self.minibatch_size,
            policy_lr=self.policy_lr,
            value_lr=self.value_lr,
            clip=self.clip,
            max_grad_norm=self.max_grad_norm,
            torch_threads=self.torch_threads,
            checkpoint_every=self.checkpoint_every,
            clip_actions=False,
        )

    def policy_kwargs(self) -> dict[str, Any]:
        return {"gnn": tuple(self.gnn), "jsmlp": tuple(self.jsmlp), "value_hidden": tuple(self.value_hidden),
                "use_gnn": self.method != "no-gnn", "control_log_std": self.control_log_std,
                "attr_log_std": self.attr_log_std}
