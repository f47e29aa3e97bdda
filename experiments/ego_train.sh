#!/usr/bin/env bash
# PoseReg on the default ego datasets (experiments/ego_data.sh): cross-subject 12 CPU-minutes, single-subject
# 6 CPU-minutes (the budget for this part is 20). Niced, one thread; rerun with --resume to continue.
set -euo pipefail
DATA=${1:-runs/ego/data}
RUNS=${2:-runs/ego}
export OMP_NUM_THREADS=1
nice -n 19 anima ego train --task estimate --method posereg --data "$DATA/cross/train" --out "$RUNS/posereg_cross" \
  --minutes 12 "${@:3}"
nice -n 19 anima ego train --task estimate --method posereg --data "$DATA/single/train" --out "$RUNS/posereg_single" \
  --minutes 6 "${@:3}"
