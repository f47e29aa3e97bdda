"""Copy each synthesis run's validation-picked model (best.pt) into the package, float16, no optimizer.

    python3 experiments/synth_ship.py [RUNS_DIR]      (default runs/synth; run dirs PROTOCOL-MODEL[-variant])

For a model with several runs of one protocol (e.g. erd with and without input noise), the one with the
lowest validation MAE is shipped; the test split plays no part. Prints what was shipped and its size.
"""

from __future__ import annotations

import sys
from pathlib import Path

from anima.checkpoint import save_checkpoint
from anima.synthesize.checkpoints import read_payload, shipped_path, shipped_payload
from anima.synthesize.data import PROTOCOLS
from anima.synthesize.models import MODELS


def main(runs: Path) -> None:
    total = 0
    for protocol in PROTOCOLS:
        for model in MODELS:
            candidates = [(read_payload(d)["val"]["val_mae"], d) for d in sorted(runs.glob(f"{protocol}-{model}*"))
                          if (d / "best.pt").is_file()]
            if not candidates:
                print(f"{protocol} {model}: no run with a best.pt under {runs}")
                continue
            val_mae, best = min(candidates)
            payload = read_payload(best)
            target = shipped_path(protocol, model)
            save_checkpoint(target, shipped_payload(payload))
            total += target.stat().st_size
            others = ", ".join(f"{d.name} {v:.3f}" for v, d in candidates if d != best)
            print(f"{protocol} {model}: {best.name} (step {payload['step']}, {payload['cpu_seconds']:.0f} CPU s, "
                  f"val MAE {val_mae:.3f}{'; beat ' + others if others else ''}) -> {target} "
                  f"({target.stat().st_size / 1e3:.0f} kB)")
    print(f"total {total / 1e6:.2f} MB")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/synth"))
