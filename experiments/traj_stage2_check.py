"""Issue 11 check: the stage-2 sampler with its KL summed over the K maps, against stage 1, on validation.

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/traj_stage2_check.py --scene hotel

Takes the frozen CVAE of the shipped ``<scene>.ckpt`` as stage 1 (that file's stage 2 was trained with the
KL averaged over K, the defect), trains a new stage 2 on it with the current code and the shipped stage's
schedule (4 epochs, lr halved every 2, 128 agent slots) for the same number of optimizer steps as the shipped
stage 2 (read from its checkpoint; a step count, not a time budget, so a loaded machine changes nothing but
the wall-clock), then scores on the scene's
**val** files (K = 20): stage 1 (20 prior samples), the shipped stage 2, and the new stage 2 at its best
validation epoch. Prints one JSON object with the three scores and the commands; never reads the test files.
Resumable: rerunning continues the stage-2 run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import torch

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.paths import PRETRAINED

STAGE2 = ["--epochs", "4", "--lr-decay-every", "2", "--agents-per-batch", "128", "--checkpoint-every", "25"]
TRAJ = [sys.executable, "-m", "anima.traj"]


def stage1_from_shipped(scene: str, run: Path) -> None:
    """Write ``run/stage1.ckpt`` (finished) holding the CVAE weights of the shipped checkpoint."""
    if (run / "stage1.ckpt").exists():
        return
    shipped = load_checkpoint(PRETRAINED / "traj" / f"{scene}.ckpt")
    model = {k: v.float() if v.is_floating_point() else v for k, v in shipped["model"].items()}
    run.mkdir(parents=True, exist_ok=True)
    save_checkpoint(run / "stage1.ckpt", {"stage": 1, "model_cfg": shipped["model_cfg"], "model": model,
                                          "sampler": None, "num_samples": 20, "sampler_use_mean": True,
                                          "done": True, "from_shipped": f"{scene}.ckpt"})


def val_score(scene: str, checkpoint: Path) -> dict:
    cmd = [*TRAJ, "eval", "--scene", scene, "--split", "val", "--run", str(checkpoint), "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    result["command"] = " ".join(["anima", "traj", *cmd[3:]])
    return result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="hotel")
    ap.add_argument("--out", type=Path, default=None, help="run folder [runs/issue11/traj-<scene>]")
    args = ap.parse_args()
    torch.set_num_threads(1)
    run = args.out or Path(f"runs/issue11/traj-{args.scene}")
    stage1_from_shipped(args.scene, run)
    steps = load_checkpoint(PRETRAINED / "traj" / f"{args.scene}.ckpt")["trained"]["global_step"]
    train = [*TRAJ, "train", "--resume", "--no-progress", "--scene", args.scene, "--out", str(run),
             "--stage", "2", *STAGE2, "--time-budget-s", "0", "--max-steps", str(steps)]
    subprocess.run(train, check=True)
    print(json.dumps({
        "scene": args.scene,
        "train_command": " ".join(["anima", "traj", *train[3:]]),
        "stage1_prior": val_score(args.scene, run / "stage1.ckpt"),
        "shipped_stage2_mean_kl": val_score(args.scene, PRETRAINED / "traj" / f"{args.scene}.ckpt"),
        "new_stage2_summed_kl": val_score(args.scene, run / "stage2_best.ckpt"),
        "log": [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()],
    }, indent=1))


if __name__ == "__main__":
    main()
