#!/usr/bin/env bash
# Smoke trainings that produce the shipped designs/controllers of every method and env (docs/results/design.md:
# these are NOT the measured comparison, which is experiments/design_compare.py). Two streams of runs, each
# niced, single-threaded, capped both by iterations (CPU) and by wall-clock minutes (the cores are shared):
# Transform2Act <= 20 iterations x 2048 steps or 10 min; random search (2 members) and no-GNN <= 6 iterations
# or 4 min. PPO cuts as design_compare.py. Resumable: rerun the script and every run continues (--resume).
#   bash experiments/design_smoke.sh            # both streams in the background (nohup), logs in OUT/*.log
set -u
OUT=${OUT:-runs/design-smoke}
mkdir -p "$OUT"
COMMON="--steps-per-iteration 2048 --epochs 3 --minibatch-size 1024 --policy-lr 3e-4 --value-lr 1e-3 \
--num-workers 1 --envs-per-worker 8 --torch-threads 1 --eval-episodes 1 --log-every 1 --resume"
stream() {
  for env in "$@"; do
    for spec in "transform2act 20 10 4" "random-search 6 4 3" "no-gnn 6 4 3"; do
      set -- $spec
      echo "=== $1-$env start $(date -u +%H:%M:%S)"
      /usr/bin/time -f "=== $1-$env wall %e s cpu %U+%S s" env OMP_NUM_THREADS=1 nice -n 19 anima design train \
        --env "$env" --method "$1" --seed 0 --population 2 --iterations "$2" --minutes "$3" --eval-every "$4" \
        --out "$OUT/$1-$env-s0" $COMMON
    done
  done
}
nohup bash -c "$(declare -f stream); COMMON='$COMMON'; OUT='$OUT'; stream locomotion-2d gap-crosser" \
  > "$OUT/stream-a.log" 2>&1 &
nohup bash -c "$(declare -f stream); COMMON='$COMMON'; OUT='$OUT'; stream swimmer locomotion-3d" \
  > "$OUT/stream-b.log" 2>&1 &
wait
