#!/usr/bin/env bash
# Train the kinematic policy (kappa) and both baselines on both protocols: six runs in parallel, niced,
# one thread each, 16 CPU-minutes of training together (kappa 3.5, aclstm 2.5, erd 2 per protocol). The task
# allows 30; on the shared 2-core machine these niced jobs got ~3-6% of a core each, so the budget was cut
# to finish within the session. Each run validates and checkpoints every 100 steps; killing this script and
# starting it again resumes every run exactly (`--resume`). The variants (ERD input noise, kappa KL weight)
# are the same command with one more flag (docs/results/synthesize.md); afterwards
# experiments/synth_ship.py ships, per protocol and model, the run with the lowest validation MAE.
#
#   experiments/synth_train.sh [RUNS_DIR]        (default runs/synth)
set -euo pipefail
RUNS=${1:-runs/synth}
export OMP_NUM_THREADS=1
mkdir -p "$RUNS"
declare -A MINUTES=([kappa]=3.5 [aclstm]=2.5 [erd]=2)
for protocol in mix cross; do
  for model in kappa erd aclstm; do
    out="$RUNS/$protocol-$model"
    resume=""
    [ -f "$out/checkpoint.pt" ] && resume="--resume"
    nohup nice -n 19 python3 -m anima.synthesize.commands train --protocol "$protocol" --model "$model" \
      --minutes "${MINUTES[$model]}" --out "$out" $resume > "$RUNS/$protocol-$model.log" 2>&1 &
  done
done
wait
tail -n 1 "$RUNS"/*.log
