"""The sweep's YAML schema (:class:`SweepConfig`) and its grid: one :class:`RunSpec` per run.

A sweep file, every key optional but ``command``::

    command: imitate          # the trainer of every run: imitate, track or design
    out: runs/sweep-walk      # parent folder: one run folder per grid point, sweep.csv beside them
    seeds: [0, 1, 2]          # one run per seed
    clips: [a.amc, b.amc]     # imitate: the clip; track: one --clips value (file, folder, glob, list file);
                              # design: not allowed. Empty: the command's default clip
    configs:                  # named variants: options of the command's config (its YAML keys)
      implicit: {rfc: implicit}
      none: {rfc: none}
    base: {iterations: 50}    # options shared by every run (a variant's own value wins)
    eval_args: [--episodes, "1"]   # extra flags of the evaluate command
    cpus_per_run: 1           # Ray CPUs each run reserves; its num_workers defaults to this
    address: ""               # Ray cluster (empty: a local Ray instance with this machine's cores)

The grid is configs x clips x seeds; run ``<config>-<clip stem>-s<seed>`` (no clip part without clips)
trains into ``<out>/<run>`` with the command's own options file, ``<out>/<run>/sweep_options.yaml``.
Relative paths are relative to the working directory, as in every anima command.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anima.config import config_from_dict, load_yaml, option
from anima.errors import ConfigError

COMMANDS = ("imitate", "track", "design")
DEFAULT_VARIANT = "default"


@dataclass(frozen=True)
class SweepConfig:
    command: str = option("", "the trainer of every run: imitate, track or design")
    out: str = option("runs/sweep", "parent folder of the run folders and of sweep.csv")
    seeds: tuple[int, ...] = option((0,), "seeds; one run each")
    clips: tuple[str, ...] = option((), "imitate: clips; track: --clips values; empty: the command's default")
    configs: Mapping[str, Any] | None = option(None, "named variants {name: {option: value}} of the command's config")
    base: Mapping[str, Any] | None = option(None, "options of the command's config shared by every run")
    eval_args: tuple[str, ...] = option((), "extra flags of the command's evaluate step (e.g. --episodes,1)")
    cpus_per_run: int = option(1, "Ray CPUs each run reserves; the run's num_workers defaults to this")
    address: str = option("", "Ray cluster address (empty: start a local Ray instance)")

    def __post_init__(self) -> None:
        problems = []
        if self.command not in COMMANDS:
            problems.append(f"command must be one of {list(COMMANDS)}, not {self.command!r}")
        if self.command == "design" and self.clips:
            problems.append("design runs take no clips")
        if not self.seeds:
            problems.append("seeds must list at least one seed")
        if self.cpus_per_run < 1:
            problems.append("cpus_per_run must be >= 1")
        for name, value in (("base", self.base), *((f"configs.{k}", v) for k, v in (self.configs or {}).items())):
            if value is not None and not isinstance(value, Mapping):
                problems.append(f"{name} must be a mapping of option: value, not {value!r}")
        if self.configs is not None and (not isinstance(self.configs, Mapping) or not self.configs):
            problems.append("configs must be a non-empty mapping of name: {option: value}")
        if problems:
            raise ConfigError("SweepConfig: " + "; ".join(problems))

    @property
    def variants(self) -> dict[str, dict[str, Any]]:
        return {str(k): dict(v or {}) for k, v in self.configs.items()} if self.configs else {DEFAULT_VARIANT: {}}


@dataclass(frozen=True)
class RunSpec:
    """One grid point: which command trains what, with which options, into which folder."""

    name: str
    command: str
    variant: str
    clip: str  # "" = the command's default
    seed: int
    options: dict[str, Any] = field(hash=False)
    run_dir: str
    eval_args: tuple[str, ...] = ()

    @property
    def labels(self) -> dict[str, Any]:
        """The table's first columns."""
        return {"run": self.name, "config": self.variant, "clip": self.clip, "seed": self.seed}


def load_sweep(path: str | Path, overrides: dict[str, Any] | None = None) -> SweepConfig:
    """The sweep file at ``path`` (then ``overrides``); errors name the file."""
    values = {**load_yaml(Path(path)), **(overrides or {})}
    try:
        return config_from_dict(SweepConfig, values)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def _clip_label(clip: str) -> str:
    stem = Path(clip.rstrip("/")).stem or clip
    return re.sub(r"[^A-Za-z0-9_.]+", "_", stem).strip("_") or "clip"


def expand_grid(cfg: SweepConfig) -> list[RunSpec]:
    """configs x clips x seeds, in that order. The run's options: ``base``, then the variant, then the seed;
    ``num_workers`` is ``cpus_per_run`` unless an option sets it."""
    clips = cfg.clips or ("",)
    specs = []
    for variant, overrides in cfg.variants.items():
        for clip in clips:
            for seed in cfg.seeds:
                name = "-".join([variant, *([_clip_label(clip)] if clip else []), f"s{seed}"])
                options = {"num_workers": cfg.cpus_per_run, **(cfg.base or {}), **overrides, "seed": int(seed)}
                specs.append(RunSpec(name, cfg.command, variant, clip, int(seed), options,
                                     str(Path(cfg.out) / name), tuple(cfg.eval_args)))
    names = [s.name for s in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"SweepConfig: two grid points share a run name {duplicates}: give clips distinct "
                          "file names, or variants distinct names")
    return specs
