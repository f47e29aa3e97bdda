#!/usr/bin/env bash
# All design runs for docs/results/design.md, one process at a time, on a 2-core CPU.
# torch-threads 1: the cores are shared, and a 2-thread OpenMP update on oversubscribed cores was 2x slower.
# --resume: a killed script continues its runs (fresh runs just start).
# Budget: <= 45 min wall clock in total. Each run: 36 PPO iterations x 8192 env steps (~295k steps),
# capped at 6 min. Settings cut from the digest for this budget (see docs/results/design.md):
# batch 50,000 -> 8,192 steps, epochs 10 -> 3, policy lr 5e-5 -> 3e-4, value lr 3e-4 -> 1e-3.
# Kept: gamma 0.995, lambda 0.95, clip 0.2, minibatch 2048, N_s 5, N_z 1, GraphConv [64,64,64], JSMLP [128,128].
set -u
OUT=${OUT:-runs/design}
COMMON="--iterations 36 --minutes 6 --steps-per-iteration 8192 --num-workers 2 --envs-per-worker 8 --epochs 3 \
--policy-lr 3e-4 --value-lr 1e-3 --torch-threads 1 --log-every 4 --resume"
mkdir -p "$OUT"
START=$(date +%s)
run() {  # name, args...
  local name=$1; shift
  echo "=== $name start $(date -u +%H:%M:%S)"
  /usr/bin/time -f "$name wall %e s" anima design train --out "$OUT/$name" $COMMON "$@" 2>&1 | grep -v -e WARNING -e '^$'
  echo "=== $name end $(date -u +%H:%M:%S)"
}
run t2a-locomotion-2d --env locomotion-2d
run rgs-locomotion-2d --env locomotion-2d --method random-search --population 4
run nognn-locomotion-2d --env locomotion-2d --method no-gnn
run t2a-locomotion-3d --env locomotion-3d
run t2a-swimmer --env swimmer
run t2a-gap-crosser --env gap-crosser
# a second random-search baseline only if it still fits in the 45-minute budget (started before minute 31)
if [ $(( $(date +%s) - START )) -lt 1860 ]; then
  run rgs-gap-crosser --env gap-crosser --method random-search --population 4
fi
echo "=== all done $(date -u +%H:%M:%S)"
