#!/usr/bin/env bash
# The figures of docs/results/ego.md: PoseReg and the mean-pose baseline on the cross-subject test
# (subjects 07, 10, 35) and on the single-subject test (last 20% of subject 16's takes, with the
# single-subject model), and the estimation loop's speed on one test video. Niced, one thread.
set -euo pipefail
DATA=${1:-runs/ego/data}
RUN=${2:-runs/ego/posereg_cross}
SINGLE_RUN=${3:-runs/ego/posereg_single}
export OMP_NUM_THREADS=1
for method in posereg mean-pose; do
  echo "cross-subject test, $method:"
  nice -n 19 anima ego eval --data "$DATA/cross/test" --run "$RUN" --method "$method" --json --per-sequence
done
if [ -d "$DATA/single/test" ]; then
  for method in posereg mean-pose; do
    echo "single-subject test, $method:"
    nice -n 19 anima ego eval --data "$DATA/single/test" --run "$SINGLE_RUN" --method "$method" --json
  done
fi
echo "estimation loop:"
nice -n 19 anima ego run "$DATA/cross/test/headcam/07_00.mp4" -o "$RUN/run_07_00.mp4" --run "$RUN" --method posereg
