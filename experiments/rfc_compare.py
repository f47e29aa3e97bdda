"""RFC-implicit vs RFC-explicit vs none (DeepMimic) on the CMU walk and agile clips, equal time budgets.

Usage: ``python experiments/rfc_compare.py [--minutes 6] [--clips walk backflip ...] [--modes ...]
[--seeds 0]``. Runs one training at a time (each uses all cores), resumes unfinished runs, skips finished
ones, evaluates each run (``anima evaluate RUN --json``) into ``runs/rfc/results/<run>.json`` and draws one
learning-curve PNG per clip into ``docs/figures/rfc_<clip>.png``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from anima.paths import MOCAP_ASSETS, data_root

ROOT = Path("runs/rfc")
FIGURES = Path("docs/figures")


def clips() -> dict[str, Path]:
    out = {"walk": MOCAP_ASSETS / "02_01.amc"}
    data = data_root()
    if data is not None:
        amc = data / "mocap" / "cmu_rfc" / "amc"
        out.update({name: amc / f"{trial}.amc" for name, trial in AGILE_CLIPS.items()})
    return out


# the thesis's eight agile clips (RFC's labels), all in ../shared/data/mocap/cmu_rfc, played on subject 08
AGILE_CLIPS = {"ballet1": "05_06", "ballet2": "05_07", "ballet3": "05_13", "backflip": "88_01",
               "cartwheel": "90_02", "jumpkick": "90_05", "sideflip": "90_08", "handspring": "90_11"}


def anima(*args: str) -> str:
    proc = subprocess.run([sys.executable, "-m", "anima.cli", *args], capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(f"anima {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return proc.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=6.0, help="training budget per run")
    ap.add_argument("--clips", nargs="*", default=["walk", "backflip", "cartwheel", "ballet1"])
    ap.add_argument("--modes", nargs="*", default=["implicit", "explicit", "none"])
    ap.add_argument("--seeds", nargs="*", type=int, default=[0])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--torch-threads", type=int, default=1, help="threads of the PPO update")
    ap.add_argument("--envs-per-worker", type=int, default=32, help="worlds batched in each rollout worker")
    args = ap.parse_args()
    available = clips()
    (ROOT / "results").mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(parents=True, exist_ok=True)
    for clip in args.clips:
        if clip not in available:
            print(f"skip {clip}: data not available", flush=True)
            continue
        runs = []
        for seed in args.seeds:
            for mode in args.modes:
                name = f"{clip}-{mode}-s{seed}"
                run, result = ROOT / name, ROOT / "results" / f"{name}.json"
                runs.append(run)
                if result.is_file():
                    continue
                print(f"train {name} for {args.minutes} min", flush=True)
                # one update thread: on cores shared with other jobs an OpenMP pool is several times slower
                anima("imitate", str(available[clip]), "--rfc", mode, "--seed", str(seed), "--minutes",
                      str(args.minutes), "--out", str(run), "--resume", "--no-progress", "--torch-threads",
                      str(args.torch_threads), "--envs-per-worker", str(args.envs_per_worker))
                metrics = json.loads(anima("evaluate", str(run), "--json", "--episodes", str(args.episodes)))
                result.write_text(json.dumps(metrics) + "\n")
                print(name, {k: metrics[k] for k in ("mpjpe_mm", "success_rate", "return")}, flush=True)
        anima("plot", *map(str, runs), "-o", str(FIGURES / f"rfc_{clip}.png"),
              "--labels", *[r.name for r in runs])
    print(json.dumps({"done": True}))


if __name__ == "__main__":
    main()
