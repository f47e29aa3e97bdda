#!/usr/bin/env bash
# PoseReg on the default ego datasets (experiments/ego_data.sh), as run for docs/results/ego.md: cross-subject
# with a 12 CPU-minute budget and single-subject with 3 (both were stopped by hand earlier, at 78 and 28 CPU
# seconds, once validation had stopped improving; the checkpoints keep the validation-picked weights).
# Niced, one thread; extra arguments (e.g. --resume) go to both.
set -euo pipefail
DATA=${1:-runs/ego/data}
RUNS=${2:-runs/ego}
export OMP_NUM_THREADS=1
nice -n 19 anima ego train --task estimate --method posereg --data "$DATA/cross/train" --out "$RUNS/posereg_cross" \
  --minutes 12 --steps-per-round 25 "${@:3}"
nice -n 19 anima ego train --task estimate --method posereg --data "$DATA/single/train" --out "$RUNS/posereg_single" \
  --minutes 3 --steps-per-round 25 "${@:3}"
