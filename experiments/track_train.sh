#!/usr/bin/env bash
# The tracker training run (issue 10): ONE run, trained in chunks with --resume until the CPU budget is
# spent, evaluated after every chunk. Safe to kill at any time (kill -9 included) and to start again: it
# continues from the run's last checkpoint (policy, optimizer, normalizer, hard-negative weights).
#
#   experiments/track_train.sh [RUN] [extra `anima track train` flags...]
#
# Env: HOURS (total training budget, default 4), CHUNK_MIN (minutes between evaluations, default 30),
# DATA (default ../shared/data), NICE (niceness of the jobs, default 0). Ablations at equal steps: RUN=runs/tracker-rfc-none ... --rfc none;
# RUN=runs/tracker-k1 ... --future-frames 1 (same HOURS).
#
# Data discipline: training clips are the train split minus a validation carve (every 10th train clip,
# written to RUN/val.txt); choices (which checkpoint to ship) use RUN/val.txt only. The test split is only
# evaluated, for the learning curve (test success against training hours) and the final numbers.
set -euo pipefail
RUN=${1:-runs/tracker}; shift || true
HOURS=${HOURS:-4}
CHUNK_MIN=${CHUNK_MIN:-30}
DATA=${DATA:-../shared/data}
SPLITS="$DATA/mocap/cmu_amc_large/splits"
export OMP_NUM_THREADS=1
mkdir -p "$RUN"

if [ ! -f "$RUN/train.txt" ]; then  # the carve is made once and never changes
  awk -v dir="$(cd "$SPLITS" && pwd)" 'NF { path = dir "/" $0; if (NR % 10 == 0) print path > "/dev/stderr"; else print path }' \
    "$SPLITS/train.txt" > "$RUN/train.txt" 2> "$RUN/val.txt"
fi

budget=$(python3 -c "print(round($HOURS * 60, 1))")
trained() { python3 -c "
from anima.checkpoint import load_checkpoint; import pathlib
p = pathlib.Path('$RUN/checkpoint.pt')
print(round(load_checkpoint(p)['state']['elapsed_s'] / 60, 1) if p.is_file() else 0.0)"; }

while python3 -c "import sys; sys.exit(0 if $(trained) < $budget else 1)"; do
  next=$(python3 -c "print(min($(trained) + $CHUNK_MIN, $budget))")
  nice -n "${NICE:-0}" anima track train --clips "$RUN/train.txt" --out "$RUN" --resume --minutes "$next" "$@"
  for split in val test; do
    list="$RUN/$split.txt"; [ "$split" = test ] && list="$SPLITS/test.txt"
    nice -n "${NICE:-0}" anima track eval "$RUN" --clips "$list" --categories "$SPLITS/../manifest.csv" --json \
      > "$RUN/eval-$split.json.tmp"
    python3 -c "
import json; m = json.load(open('$RUN/eval-$split.json.tmp'))
row = {k: m[k] for k in ('train_minutes', 'iterations', 'clips', 'success_rate', 'mpjpe_mm', 'mpjpe_global_mm',
                         'success_rate_no_residual', 'recovery_rate')}
open('$RUN/curve-$split.jsonl', 'a').write(json.dumps(row) + '\n')"
    mv "$RUN/eval-$split.json.tmp" "$RUN/eval-$split.json"
  done
  cp "$RUN/checkpoint.pt" "$RUN/checkpoint-$(trained)min.pt"  # candidates; pick by curve-val.jsonl only
done
echo "done: $(trained) min of training in $RUN; learning curves: $RUN/curve-val.jsonl, $RUN/curve-test.jsonl"
