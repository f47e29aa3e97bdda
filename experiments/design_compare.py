"""The Transform2Act comparison, resumable: every (env, method, seed) run, one at a time.

    nice -n 19 python3 experiments/design_compare.py [--out runs/design] [--steps 131072] [--seeds 0 1 2]
        [--envs ...] [--methods transform2act random-search no-gnn] [--dry-run]

Each run is ``anima design train --resume`` into ``OUT/<method>-<env>-s<seed>`` with the same number of
environment steps (``--steps``, rounded up to a multiple of ``--population`` iterations: random search
splits them over its population). A run whose ``summary.json``
already reports the target steps is skipped, so killing and restarting this script (in this session or a
later one) continues exactly where it stopped: PPO resumes from its atomic checkpoint, ``eval.csv`` from its
last row. A run already in ``--archive`` (its curves and summary, committed by
``experiments/design_report.py`` after its final evaluation) is finished too, so the comparison goes on in a
later session on a fresh checkout, where ``runs/`` is gone. Runs go in the order seed-major (every env and
method of seed 0 first), so a budget cut leaves whole seeds. Progress and wall/CPU times go to
``OUT/compare.log``.

Settings cut from the digest for a 2-core CPU (see docs/results/design.md): batch 50,000 -> ``--batch``
steps, PPO epochs 10 -> 3, minibatch 2048 -> 1024, policy lr 5e-5 -> 3e-4, value lr 3e-4 -> 1e-3. Kept:
gamma 0.995, lambda 0.95, clip 0.2, N_s 5, N_z 1, GraphConv [64, 64, 64], JSMLP [128, 128] on every layer,
value MLP [512, 256], log-std inits 0 / -2.3, 1000-step episodes. One torch thread, one process (the CPU is
shared: see docs/results/design.md).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

ENVS = ("locomotion-2d", "gap-crosser", "locomotion-3d", "swimmer")
METHODS = ("transform2act", "random-search", "no-gnn")
PPO_CUTS = ["--epochs", "3", "--minibatch-size", "1024", "--policy-lr", "3e-4", "--value-lr", "1e-3",
            "--num-workers", "1", "--envs-per-worker", "8", "--torch-threads", "1"]


def run_name(method: str, env: str, seed: int) -> str:
    return f"{method}-{env}-s{seed}"


def iterations_for(steps: int, batch: int, population: int) -> int:
    """PPO iterations of every method: ``steps`` rounded up to whole iterations, and to a multiple of the
    random-search population (which splits them over its members), so all methods get the same steps."""
    return population * math.ceil(math.ceil(steps / batch) / population)


ARCHIVE = Path(__file__).with_name("design_compare_runs")


def finished(run: Path, target_steps: int, archive: Path = ARCHIVE) -> bool:
    """Whether ``run`` (in the output folder, or archived under its name) reached ``target_steps``."""
    for path in (run / "summary.json", archive / run.name / "summary.json"):
        if path.is_file() and json.loads(path.read_text()).get("env_steps", 0) >= target_steps:
            return True
    return False


def train_command(args: argparse.Namespace, method: str, env: str, seed: int) -> tuple[list[str], int]:
    its = iterations_for(args.steps, args.batch, args.population)
    cmd = ["anima", "design", "train", "--env", env, "--method", method, "--seed", str(seed),
           "--out", str(args.out / run_name(method, env, seed)), "--iterations", str(its),
           "--steps-per-iteration", str(args.batch), "--population", str(args.population),
           "--eval-every", str(args.eval_every), "--eval-episodes", str(args.eval_episodes),
           "--log-every", "5", "--resume", *PPO_CUTS]
    return cmd, its * args.batch


def log(out: Path, line: str) -> None:
    print(line, flush=True)
    with (out / "compare.log").open("a") as f:
        f.write(line + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs/design"))
    # 36 runs x 131,072 steps at ~290 env steps per CPU-second (smoke runs, docs/results/design.md) ~ 4.5 CPU-h
    parser.add_argument("--steps", type=int, default=131_072, help="env steps per run (all methods)")
    parser.add_argument("--batch", type=int, default=8192, help="env steps per PPO iteration")
    parser.add_argument("--population", type=int, default=16, help="random-search designs")
    parser.add_argument("--eval-every", type=int, default=4, help="iterations between evaluations (4 curve points)")
    parser.add_argument("--eval-episodes", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=ENVS)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--archive", type=Path, default=ARCHIVE, help="finished runs of earlier sessions")
    parser.add_argument("--dry-run", action="store_true", help="print the commands only")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        for env in args.envs:
            for method in args.methods:
                cmd, target = train_command(args, method, env, seed)
                run = args.out / run_name(method, env, seed)
                if finished(run, target, args.archive):
                    continue
                if args.dry_run:
                    print(" ".join(cmd))
                    continue
                log(args.out, f"=== {run.name} start {time.strftime('%H:%M:%S', time.gmtime())} UTC: {' '.join(cmd)}")
                cpu0, wall0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.time()
                code = subprocess.call(cmd)
                cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
                log(args.out, f"=== {run.name} exit {code} wall {time.time() - wall0:.0f} s cpu {cpu:.0f} s")
                if code != 0:
                    return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
