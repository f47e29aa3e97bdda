"""Train AgentFormer on the five ETH/UCY scenes, ship each checkpoint, then the no-agent-aware ablation.

Usage: ``OMP_NUM_THREADS=1 python experiments/traj_train_all.py [--scenes eth hotel ...] [--ablation eth
hotel]``. Every training step resumes (``--resume``), so killing and re-running this script continues where
it stopped. Sized for a shared 2-core CPU and a total budget of about 80 minutes: each stage stops at its
epoch count or its training-time budget, whichever comes first.

Per scene: stage 1 (CVAE), then stage 2 (sampler). Stage 2, the full method (the sampler's K latents at
test time), is shipped to ``src/anima/assets/pretrained/traj/<scene>.ckpt``; then both stages are scored on
the test split (stage 1 with K prior samples). Nothing is chosen on the test split.
Results go to ``runs/traj-results/*.json``
(one JSON object each, with the command that produced it); logs to ``runs/traj-<scene>/``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

STAGE1 = ["--epochs", "8", "--lr-decay-every", "3", "--time-budget-s", "330", "--checkpoint-every", "25"]
STAGE2 = ["--epochs", "4", "--lr-decay-every", "2", "--agents-per-batch", "128", "--time-budget-s", "210",
          "--checkpoint-every", "25"]
RESULTS = Path("runs/traj-results")
TRAJ = [sys.executable, "-m", "anima.traj"]


def sh(cmd: list[str], log: Path) -> tuple[str, float]:
    """Run ``cmd``; stderr goes to ``log``. Returns (stdout, wall-clock seconds)."""
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    with open(log, "a") as f:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=f, text=True)
    wall = time.time() - t0
    print(proc.stdout.strip()[-1500:], f"[{wall:.0f} s]", flush=True)
    if proc.returncode:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    return proc.stdout, wall


def record(name: str, payload: dict) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload) + "\n")


def evaluate(scene: str, run: str | None, name: str, log: Path, split: str = "test") -> dict:
    cmd = [*TRAJ, "eval", "--scene", scene, "--split", split, "--json"]
    if run:
        cmd += ["--run", run]
    out, wall = sh(cmd, log)
    result = json.loads(out.strip().splitlines()[-1])
    result.update(split=split, command=" ".join(["anima", *cmd[2:]]).replace("anima.traj", "traj"),
                  wall_s=round(wall, 1))
    record(name, result)
    return result


def train_stage(scene: str, run: Path, stage: int, extra: list[str], name: str) -> None:
    done_file = RESULTS / f"{name}.json"
    if done_file.exists():
        return
    log = run / "stderr.log"
    flags = STAGE1 if stage == 1 else STAGE2
    cmd = [*TRAJ, "train", "--resume", "--no-progress", "--scene", scene, "--out", str(run), "--stage",
           str(stage), *flags, *extra]
    _, wall = sh(cmd, log)
    logs = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines() if line.strip()]
    from anima.checkpoint import load_checkpoint

    state = load_checkpoint(run / f"stage{stage}.ckpt")
    record(name, {"scene": scene, "stage": stage, "command": " ".join(["anima", "traj", *cmd[3:]]),
                  "train_s": round(state["elapsed_s"], 1), "steps": state["global_step"],
                  "epochs_done": state["epoch"], "wall_s_this_call": round(wall, 1), "last_log": logs[-1]})


def ship(scene: str, run: Path, log: Path) -> None:
    """Ship stage 2 (the full method: sampler latents at test time), then score both stages on test.

    The last-epoch validation scores of both stages (the same 100 windows, K = 20) are recorded beside it.
    """
    from anima.paths import PRETRAINED
    from anima.traj.train import export_pretrained

    dest = PRETRAINED / "traj" / f"{scene}.ckpt"
    if (RESULTS / f"{scene}_agentformer.json").exists() and dest.exists():
        return
    val = {st: json.loads((RESULTS / f"{scene}_train_{st}.json").read_text())["last_log"]
           for st in ("stage1", "stage2")}
    best = "stage2"
    export_pretrained(run / f"{best}.ckpt", dest)
    print(f"shipped {best} as {dest} ({dest.stat().st_size / 1e6:.2f} MB)", flush=True)
    other = "stage2" if best == "stage1" else "stage1"
    evaluate(scene, str(run / f"{other}.ckpt"), f"{scene}_{other}", log)
    result = evaluate(scene, None, f"{scene}_agentformer", log)
    result.update(shipped_stage=best, val_last_epoch=val, size_bytes=dest.stat().st_size)
    record(f"{scene}_agentformer", result)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="*", default=["eth", "hotel", "zara1", "zara2", "univ"])
    ap.add_argument("--ablation", nargs="*", default=["eth", "hotel"])
    args = ap.parse_args()
    for scene in args.scenes:
        run = Path(f"runs/traj-{scene}")
        run.mkdir(parents=True, exist_ok=True)
        extra = ["--train-stride", "1"] if scene == "univ" else []  # univ's training set is the smallest
        train_stage(scene, run, 1, extra, f"{scene}_train_stage1")
        train_stage(scene, run, 2, [], f"{scene}_train_stage2")
        ship(scene, run, run / "stderr.log")
    for scene in args.ablation:
        run = Path(f"runs/traj-{scene}-noaa")
        run.mkdir(parents=True, exist_ok=True)
        train_stage(scene, run, 1, ["--no-agent-aware"], f"{scene}_noaa_train_stage1")
        if not (RESULTS / f"{scene}_noaa_stage1.json").exists():
            evaluate(scene, str(run / "stage1.ckpt"), f"{scene}_noaa_stage1", run / "stderr.log")
    print(json.dumps({"done": True}), flush=True)


if __name__ == "__main__":
    main()
