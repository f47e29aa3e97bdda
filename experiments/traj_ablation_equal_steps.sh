#!/usr/bin/env bash
# The no-agent-aware ablation at the same number of optimizer steps as the full model's stage 1 (the
# 330 s budget gives the cheaper plain-attention model more steps). Same seed and schedule, so the first N
# steps are exactly those of the budgeted run. Writes runs/traj-results/<scene>_noaa_equal_steps.json.
set -euo pipefail
export OMP_NUM_THREADS=1
for scene in "$@"; do
  steps=$(python3 -c "import json; print(json.load(open('runs/traj-results/${scene}_train_stage1.json'))['steps'])")
  run=runs/traj-${scene}-noaa-${steps}steps
  python3 -m anima.traj train --resume --no-progress --scene "$scene" --out "$run" --stage 1 --epochs 8 \
    --lr-decay-every 3 --checkpoint-every 25 --no-agent-aware --max-steps "$steps" 2>>"$run.stderr.log" | tail -1
  python3 -m anima.traj eval --scene "$scene" --run "$run/stage1.ckpt" --json \
    | python3 -c "import json,sys; r=json.loads(sys.stdin.read()); r['steps']=$steps; r['command']='anima traj eval --scene $scene --run $run/stage1.ckpt --json'; print(json.dumps(r))" \
    | tee "runs/traj-results/${scene}_noaa_equal_steps.json"
done
