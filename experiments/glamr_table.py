"""Print the markdown results table of ``experiments/glamr_eval_all.sh`` (one JSON per method) with the ratios
the issue's targets are stated in.

    python3 experiments/glamr_table.py [runs/glamr/eval]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ORDER = ("static", "linear", "last-pose", "convae", "glamr-direct", "glamr-noopt", "glamr")
COLUMNS = ("g_mpjpe", "pa_mpjpe_visible", "pa_mpjpe_occluded", "accel", "run_seconds_per_10s_video")


def main(folder: Path) -> None:
    rows = {m: json.loads((folder / f"{m}.json").read_text()) for m in ORDER
            if (folder / f"{m}.json").is_file() and (folder / f"{m}.json").stat().st_size}
    print("| method | " + " | ".join(COLUMNS) + " |")
    print("|---" * (len(COLUMNS) + 1) + "|")
    for m, r in rows.items():
        print(f"| {m} | " + " | ".join(f"{r[c]:.1f}" if c != COLUMNS[-1] else f"{r[c]:.2f}" for c in COLUMNS) + " |")
    any_row = next(iter(rows.values()))
    print(f"\n{any_row['windows']} windows, {any_row['sequences']} sequences, {any_row['frames']} frames, "
          f"{any_row['samples']} samples")
    ratios = (("infiller PA-MPJPE occluded, glamr / linear (target <= 0.75)", "glamr", "linear", "pa_mpjpe_occluded"),
              ("G-MPJPE, glamr / static (target <= 0.5)", "glamr", "static", "g_mpjpe"),
              ("G-MPJPE, glamr / glamr-noopt (target < 1)", "glamr", "glamr-noopt", "g_mpjpe"),
              ("G-MPJPE, ego trajectory / direct 6-DoF, no optimization", "glamr-noopt", "glamr-direct", "g_mpjpe"))
    for label, a, b, key in ratios:
        if a in rows and b in rows:
            print(f"{label}: {rows[a][key] / rows[b][key]:.3f}")

if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/glamr/eval"))
