"""``anima sweep CONFIG.yaml``: a grid of training runs as Ray tasks, then one table of their evaluations."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

FLAG_FIELDS = ("command", "out", "seeds", "clips", "cpus_per_run", "address")  # the rest: YAML only


def _sweep(args: argparse.Namespace) -> int:
    from anima.sweep.grid import expand_grid, load_sweep
    from anima.sweep.table import markdown_table

    overrides = {name: getattr(args, name) for name in FLAG_FIELDS if getattr(args, name) is not None}
    cfg = load_sweep(args.config, overrides)
    specs = expand_grid(cfg)
    if args.dry_run:
        for spec in specs:
            print(f"{spec.name}: anima {spec.command} -> {spec.run_dir} {spec.options}")
        return 0
    try:
        from anima.sweep.run import TABLE_FILE, run_sweep
    except ModuleNotFoundError as exc:
        if exc.name != "ray":
            raise
        print("anima sweep needs Ray: pip install 'anima[ray]'")
        return 1
    print(f"sweep: {len(specs)} runs of anima {cfg.command} -> {cfg.out}", flush=True)
    rows = run_sweep(cfg, report=lambda line: print(line, flush=True))
    print(markdown_table(rows))
    print(f"table: {Path(cfg.out) / TABLE_FILE}")
    return 0 if all(row["status"].startswith("ok") for row in rows) else 1


def register(sub: argparse._SubParsersAction) -> None:
    from anima.config import field_help
    from anima.sweep.grid import SweepConfig

    p = sub.add_parser("sweep", help="a grid of runs (seeds x clips x configs) as Ray tasks, one evaluation table",
                       description="Train every grid point of CONFIG.yaml as a Ray task (each a normal run folder), "
                                   "then print one markdown table of their evaluations and write OUT/sweep.csv. "
                                   "YAML schema: the anima.sweep.grid docstring and docs/results/scale.md.",
                       epilog="example: anima sweep sweep.yaml --dry-run; anima sweep sweep.yaml --address auto")
    p.add_argument("config", type=Path, help="sweep YAML: command, out, seeds, clips, configs, base, eval_args, "
                                             "cpus_per_run, address")
    p.add_argument("--dry-run", action="store_true", help="list the runs and their options, run nothing")
    for f in dataclasses.fields(SweepConfig):
        if f.name in FLAG_FIELDS:
            p.add_argument("--" + f.name.replace("_", "-"), dest=f.name, default=None,
                           help=f"{field_help(SweepConfig, f.name)} (overrides the YAML)")
    p.set_defaults(func=_sweep)
