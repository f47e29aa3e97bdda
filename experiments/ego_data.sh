#!/usr/bin/env bash
# The default ego datasets (docs/results/ego.md): cross-subject train (60 train-split clips, seeded subset),
# cross-subject test (subjects 07, 10, 35, unseen in the train split) and single-subject (30 clips of
# subject 16, each take cut 80/20 into train/test). 64 px, seed 0. Niced, one thread.
set -euo pipefail
DATA=${ANIMA_DATA:-../shared/data}/mocap/cmu_amc_large
OUT=${1:-runs/ego/data}  # runs/ is git-ignored
export OMP_NUM_THREADS=1 LP_NUM_THREADS=1
nice -n 19 anima ego render --clips "$DATA/splits/train.txt" --max-clips 60 --out "$OUT/cross/train" --seed 0
nice -n 19 anima ego render --clips "$DATA/subjects/07" "$DATA/subjects/10" "$DATA/subjects/35" \
  --out "$OUT/cross/test" --seed 1
nice -n 19 anima ego render --clips "$DATA/subjects/16" --max-clips 30 --tail 0.2 --out "$OUT/single" --seed 2
