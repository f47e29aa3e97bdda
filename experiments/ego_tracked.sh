#!/usr/bin/env bash
# Part 2 figures of docs/results/ego.md (the humanoid in the loop), niced, one thread:
# 1. pick the hand-over (smooth, max_joint_error) on the validation takes carved from the training split
#    (its pick is TrackedConfig's default), 2. calibrate the fail-safe on the training split and ship it,
# 3. the cross-subject test: PoseReg raw and smoothed, tracked with and without the fail-safe, and the raw
#    hand-over (no smoothing, the tracker's own fall threshold), 4. the whole loop's speed on one test video.
set -euo pipefail
DATA=${1:-runs/ego/data}
OUT=${2:-runs/ego/tracked}
export OMP_NUM_THREADS=1
mkdir -p "$OUT"
[ -f "$OUT/select.json" ] || nice -n 19 python3 experiments/ego_tracked_select.py "$DATA/cross/train" "$OUT/select.json"
nice -n 19 anima ego failsafe --data "$DATA/cross/train" -o src/anima/assets/pretrained/ego/failsafe.json
TEST="$DATA/cross/test"
run() { echo "$*"; nice -n 19 anima ego eval --data "$TEST" --json --per-sequence "$@"; }
run --method posereg
run --method posereg --smooth 2
run --method tracked
run --method tracked --failsafe none
run --method tracked --failsafe none --smooth 0 --max-joint-error 0.5
nice -n 19 anima ego run "$TEST/headcam/07_00.mp4" -o "$OUT/run_07_00.mp4"
