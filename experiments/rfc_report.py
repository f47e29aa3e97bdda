"""Markdown tables of the RFC comparison: final metrics of every run and its time to success.

Usage: ``python experiments/rfc_report.py [runs/rfc] [extra run dirs...]``; reads each run's
``results/<run>.json`` (from ``rfc_compare.py``, or evaluates runs given explicitly) and ``eval.csv``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from anima.imitate.train import time_to_success


def evaluate(run: Path) -> dict:
    out = subprocess.run([sys.executable, "-m", "anima.cli", "evaluate", str(run), "--json"], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


def main() -> None:
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/rfc")
    rows = [(p.stem, json.loads(p.read_text()), root / p.stem) for p in sorted((root / "results").glob("*.json"))]
    rows += [(Path(r).name, evaluate(Path(r)), Path(r)) for r in sys.argv[2:]]
    print("| run | train min | steps | success | success w/o residual | MPJPE mm | global MPJPE mm | accel err "
          "| imitation return | residual N (% weight) | residual N m | first success (min / steps) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, m, run in rows:
        first = time_to_success(run)
        if first:
            when = f"{first['time_s'] / 60:.1f} / {int(first['env_steps']):,}"
        else:
            when = "not within budget" if (run / "eval.csv").is_file() else "n/a (trained without eval.csv)"
        print(f"| {name} | {m['train_minutes']:.1f} | {m['env_steps']:,} | {m['success_rate']:.2f} | "
              f"{m['success_rate_no_residual']:.2f} | {m['mpjpe_mm']:.1f} | {m['mpjpe_global_mm']:.1f} | "
              f"{m['accel_err']:.2f} | {m['return']:.1f} | {m['residual_force_n']:.1f} "
              f"({m['residual_force_pct_weight']:.1f}%) | {m['residual_torque_nm']:.1f} | {when} |")


if __name__ == "__main__":
    main()
