"""Run a sweep: every grid point as a Ray task, then one table of every run's evaluation.

A task trains its run with the command's own CLI (``anima imitate ... --resume``, ``anima track train``,
``anima design train``) into a normal run folder, then evaluates it with the command's ``--json``
evaluation, whose scalar entries become the run's table row (``<run>/evaluation.json`` keeps the whole
object). Both steps run inside the Ray worker's process (no second interpreter to start per run); their
output goes to ``<run>/sweep.log``. Because training resumes from the run's checkpoint, a task that Ray
retries (its worker died) continues the run, and running a sweep again re-trains nothing: a run whose
``evaluation.json`` holds the same options is taken as it is.

The table: ``<out>/sweep.csv`` (rewritten atomically after each finished run, so an interrupted sweep
keeps what it has) and a markdown table printed at the end; columns ``run, config, clip, seed, status``
and then every evaluation metric.
"""

from __future__ import annotations

import contextlib
import io
import json
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import ray
import yaml
from ray.exceptions import RayError

from anima.atomic import atomic_write_text
from anima.errors import ConfigError
from anima.rl.ray_backend import cluster_cpus, connect
from anima.sweep.grid import RunSpec, SweepConfig, expand_grid
from anima.sweep.table import write_table

OPTIONS_FILE = "sweep_options.yaml"
EVAL_FILE = "evaluation.json"
LOG_FILE = "sweep.log"
TABLE_FILE = "sweep.csv"


# ---------------------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------------------
def train_argv(spec: RunSpec) -> list[str]:
    """The ``anima`` command line that trains ``spec`` (resuming its checkpoint when there is one)."""
    options = str(Path(spec.run_dir) / OPTIONS_FILE)
    common = ["--out", spec.run_dir, "--config", options, "--resume"]
    if spec.command == "imitate":
        return ["imitate", *([spec.clip] if spec.clip else []), *common, "--no-progress"]
    if spec.command == "track":
        return ["track", "train", *(["--clips", spec.clip] if spec.clip else []), *common]
    return ["design", "train", *common]


def eval_argv(spec: RunSpec) -> list[str]:
    """The ``anima`` command line that evaluates the trained ``spec`` as one JSON object."""
    if spec.command == "imitate":
        head = ["evaluate", spec.run_dir]
    elif spec.command == "track":
        head = ["track", "eval", spec.run_dir, "--clips", spec.clip or _track_training_clips(spec)]
    else:
        head = ["design", "evaluate", spec.run_dir]
    return [*head, "--json", *spec.eval_args]


def _track_training_clips(spec: RunSpec) -> str:
    clips = spec.options.get("clips")
    if not clips:
        raise ConfigError(f"{spec.name}: a track run needs clips (the sweep's clips or a clips option)")
    return ",".join(clips) if isinstance(clips, list | tuple) else str(clips)


def _anima(argv: list[str], log_path: Path) -> tuple[int, str]:
    """Run ``anima ARGV`` in this process; its stdout is returned and, with its stderr, appended to the log."""
    from anima.cli import main

    out = io.StringIO()
    with open(log_path, "a") as log:
        log.write(f"$ anima {' '.join(argv)}\n")
        log.flush()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(log):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse rejects a flag
                code = exc.code if isinstance(exc.code, int) else 1
            except Exception:
                traceback.print_exc()
                code = 1
        log.write(out.getvalue())
    return int(code or 0), out.getvalue()


def _scalars(metrics: dict[str, Any], taken: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if k not in taken and isinstance(v, int | float | str | bool)}


def _earlier_result(run: Path, spec: RunSpec) -> dict[str, Any] | None:
    path = run / EVAL_FILE
    if not path.is_file():
        return None
    saved = json.loads(path.read_text())
    same = saved.get("options") == spec.options and saved.get("eval_args") == list(spec.eval_args)
    return saved["metrics"] if same else None


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Train and evaluate one grid point; returns its table row (``status`` says what went wrong, if
    anything, and where the log is)."""
    run = Path(spec.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run / OPTIONS_FILE, yaml.safe_dump(spec.options, sort_keys=False))
    row = dict(spec.labels)
    earlier = _earlier_result(run, spec)
    if earlier is not None:
        return {**row, "status": "ok (earlier run)", **_scalars(earlier, row)}
    log_path = run / LOG_FILE
    code, _ = _anima(train_argv(spec), log_path)
    if code:
        return {**row, "status": f"train failed (exit {code}, see {log_path})"}
    code, out = _anima(eval_argv(spec), log_path)
    lines = out.strip().splitlines()
    if code or not lines:
        return {**row, "status": f"evaluate failed (exit {code}, see {log_path})"}
    metrics = json.loads(lines[-1])
    record = {"options": spec.options, "eval_args": list(spec.eval_args), "metrics": metrics}
    atomic_write_text(run / EVAL_FILE, json.dumps(record, indent=1) + "\n")
    return {**row, "status": "ok", **_scalars(metrics, row)}


# ---------------------------------------------------------------------------------------------------------
# The sweep and its table
# ---------------------------------------------------------------------------------------------------------
def run_sweep(cfg: SweepConfig, report: Callable[[str], Any] = print) -> list[dict[str, Any]]:
    """Every run of the grid as a Ray task (``cpus_per_run`` CPUs each); the rows in grid order.
    ``<out>/sweep.csv`` is rewritten after each finished run; ``report`` gets one line per run."""
    specs = expand_grid(cfg)
    table = Path(cfg.out) / TABLE_FILE
    owns = connect(cfg.address)
    try:
        if cfg.cpus_per_run > cluster_cpus():
            raise ConfigError(f"SweepConfig: cpus_per_run {cfg.cpus_per_run} > the cluster's {cluster_cpus()} CPUs "
                              "(no run could ever start)")
        task = ray.remote(num_cpus=cfg.cpus_per_run)(run_one)
        pending = {task.remote(spec): spec for spec in specs}
        rows: dict[str, dict[str, Any]] = {}
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ref)
            try:
                rows[spec.name] = ray.get(ref)
            except RayError as exc:
                rows[spec.name] = {**spec.labels, "status": f"task failed: {str(exc).splitlines()[0]}"}
            write_table(table, [rows[s.name] for s in specs if s.name in rows])
            report(f"[{len(rows)}/{len(specs)}] {spec.name}: {rows[spec.name]['status']}")
    finally:
        if owns:
            ray.shutdown()
    return [rows[s.name] for s in specs]
