#!/usr/bin/env bash
# Forecasting figures of docs/results/ego.md: train the ERD (two input-noise levels, picked on validation)
# and acLSTM baselines on the cross-subject training takes (niced, one thread, checkpointed; the ERD run with
# noise 0.05 was stopped by hand at step 1,950, 82 CPU s), then e_pose_1s / e_pose_3s on the cross-subject
# test from PoseReg's estimate of each past second: hold, the ERDs, acLSTM.
set -euo pipefail
DATA=${1:-runs/ego/data}
OUT=${2:-runs/ego/forecast}
export OMP_NUM_THREADS=1
train() { nice -n 19 anima ego train --task forecast --data "$DATA/cross/train" "$@"; }
[ -f "$OUT/erd/forecast.pt" ] || train --method erd --out "$OUT/erd" --minutes 4
[ -f "$OUT/erd_noise03/forecast.pt" ] || train --method erd --erd-noise 0.3 --out "$OUT/erd_noise03" --minutes 3
[ -f "$OUT/aclstm/forecast.pt" ] || train --method aclstm --out "$OUT/aclstm" --minutes 5
run() { echo "$*"; nice -n 19 anima ego eval --task forecast --data "$DATA/cross/test" --json --per-sequence "$@"; }
run --method hold
run --method erd --forecaster "$OUT/erd"
run --method erd --forecaster "$OUT/erd_noise03"
run --method aclstm --forecaster "$OUT/aclstm"
