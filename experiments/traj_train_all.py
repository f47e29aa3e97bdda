"""Reproduce the shipped AgentFormer checkpoints: both stages on the five ETH/UCY scenes, every choice on val.

    OMP_NUM_THREADS=1 nohup nice -n 19 python3 experiments/traj_train_all.py > runs/traj/train_all.log 2>&1 &

Resumable: every training call passes ``--resume``, so killing and rerunning continues where it stopped (a
stage that ended on its time budget continues when ``--scale`` is raised). Per scene, about 1 h of CPU
(issue 11): stage 1 (CVAE) for up to 40 min, then stage 2 (sampler) on the best stage-1 epoch for up to
20 min (``--scale`` multiplies both budgets); each stage keeps its best-validation epoch
(``stage<N>_best.ckpt``, scored on 100 of the scene's ``val`` windows) and stops early once validation has
not improved for ``patience`` epochs.

The shipped stage is chosen on the **full val split** (minADE20 + minFDE20; stage 1 = 20 prior samples,
stage 2 = the sampler's 20 latents) and copied to ``src/anima/assets/pretrained/traj/<scene>.ckpt`` only with
``--ship``; then, and only then, both stages are scored once on the test split. Results (one JSON object
each, with its command) go to ``runs/traj/results/``; ``experiments/traj_report.py`` prints the tables from
the shipped files.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

WIDTH = ["--d-model", "128", "--num-heads", "8", "--ff-dim", "256", "--mlp-hidden", "256,128"]
# bfloat16 autocast: faster steps where the CPU has AMX (benchmarks/traj_precision.py), validation in float32
PRECISION = ["--precision", "bfloat16"]
STAGE1 = ["--epochs", "30", "--lr", "5e-4", "--lr-decay-every", "6", "--variety-samples", "20",
          "--patience", "4", "--checkpoint-every", "25", *WIDTH, *PRECISION]
STAGE2 = ["--epochs", "12", "--lr", "5e-4", "--lr-decay-every", "4", "--agents-per-batch", "128",
          "--patience", "3", "--checkpoint-every", "25", *PRECISION]
BUDGET_S = {1: 2400.0, 2: 1200.0}  # wall-clock per stage at --scale 1 (issue 11: ~1 h of CPU per scene)
RUNS = Path("runs/traj")
RESULTS = RUNS / "results"
TRAJ = [sys.executable, "-m", "anima.traj"]


def sh(cmd: list[str], log: Path) -> str:
    """Run ``cmd`` (stderr appended to ``log``); returns its stdout."""
    print(f"[{time.strftime('%H:%M:%S')}] $", " ".join(cmd), flush=True)
    with open(log, "a") as f:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=f, text=True)
    print(proc.stdout.strip()[-1500:], flush=True)
    if proc.returncode:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    return proc.stdout


def record(name: str, payload: dict) -> dict:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload) + "\n")
    return payload


def score(scene: str, checkpoint: Path, split: str, log: Path) -> dict:
    cmd = [*TRAJ, "eval", "--scene", scene, "--split", split, "--run", str(checkpoint), "--json"]
    result = json.loads(sh(cmd, log).strip().splitlines()[-1])
    result.update(split=split, command=" ".join(["anima", "traj", *cmd[3:]]))
    return result


def train_scene(scene: str, scale: float) -> Path:
    run = RUNS / scene
    run.mkdir(parents=True, exist_ok=True)
    for stage, flags in ((1, STAGE1), (2, STAGE2)):
        cmd = [*TRAJ, "train", "--resume", "--no-progress", "--scene", scene, "--out", str(run),
               "--stage", str(stage), "--time-budget-s", f"{BUDGET_S[stage] * scale:.0f}", *flags]
        sh(cmd, run / "stderr.log")
    return run


def choose_and_ship(scene: str, run: Path, ship: bool) -> None:
    """Pick the stage on the full val split; with ``ship``, export it and score both stages on test once."""
    from anima.paths import PRETRAINED
    from anima.traj.train import export_pretrained

    log = run / "stderr.log"
    stages = ("stage1", "stage2")
    recorded = RESULTS / f"{scene}_val.json"
    newest = max((run / f"{st}_best.ckpt").stat().st_mtime for st in stages)
    if recorded.is_file() and recorded.stat().st_mtime > newest:  # scored after the last training: reuse
        val = {st: json.loads(recorded.read_text())[st] for st in stages}
    else:
        val = {st: score(scene, run / f"{st}_best.ckpt", "val", log) for st in stages}
    chosen = min(val, key=lambda st: val[st]["ade"] + val[st]["fde"])
    record(f"{scene}_val", {"chosen": chosen, **val})
    if not ship:
        print(f"{scene}: validation picks {chosen}; rerun with --ship to export it", flush=True)
        return
    dest = PRETRAINED / "traj" / f"{scene}.ckpt"
    export_pretrained(run / f"{chosen}_best.ckpt", dest)
    record(f"{scene}_test", {"shipped": chosen, "size_bytes": dest.stat().st_size,
                             **{st: score(scene, run / f"{st}_best.ckpt", "test", log) for st in val}})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=["eth", "hotel", "zara1", "zara2", "univ"])
    ap.add_argument("--ship", action="store_true", help="export the validation-chosen stage and score it on test")
    ap.add_argument("--scale", type=float, default=1.0, help="multiply both stages' time budgets")
    args = ap.parse_args()
    for scene in args.scenes:
        choose_and_ship(scene, train_scene(scene, args.scale), args.ship)
    print(json.dumps({"done": True}), flush=True)


if __name__ == "__main__":
    main()
