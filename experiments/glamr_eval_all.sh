#!/usr/bin/env bash
# Every method of `anima glamr eval` on the test sequences with the shipped models; one JSON per method.
# Usage: bash experiments/glamr_eval_all.sh [DATA_DIR] [OUT_DIR]   (defaults: runs/glamr/data/test runs/glamr/eval)
set -euo pipefail
DATA=${1:-runs/glamr/data/test}
OUT=${2:-runs/glamr/eval}
mkdir -p "$OUT"
export OMP_NUM_THREADS=1
for m in static linear last-pose convae glamr-noopt glamr-direct glamr; do
  nice -n 19 anima glamr eval --data "$DATA" --model "$m" --samples 5 --json > "$OUT/$m.json"
  echo "$m: $(cat "$OUT/$m.json")"
done
