#!/usr/bin/env bash
# Choices on the VALIDATION clips (held out of the training folder; never the test split): the methods without
# optimization and the optimization grid with the trained ego predictor. One JSON line per row.
# Usage: bash experiments/glamr_val_pick.sh RUN [DATA_DIR] [OUT_DIR]   (defaults: runs/glamr/data/train runs/glamr/val)
set -euo pipefail
RUN=$1
DATA=${2:-runs/glamr/data/train}
OUT=${3:-runs/glamr/val}
mkdir -p "$OUT"
export OMP_NUM_THREADS=1
for m in static linear convae glamr-noopt glamr-direct; do
  nice -n 19 anima glamr eval --data "$DATA" --split val --run "$RUN" --model "$m" --samples 5 --json > "$OUT/$m.json"
  echo "$m: $(cat "$OUT/$m.json")"
done
nice -n 19 python3 experiments/glamr_optim_check.py "$DATA" --run "$RUN" --predictor network \
  --grid cam_smooth_order=1,2 w_reg=10,30,100 w_rot=0.1 | tee "$OUT/optim_grid.jsonl"
