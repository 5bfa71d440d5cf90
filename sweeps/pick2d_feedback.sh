#!/usr/bin/env bash
# Issue 3's comparison on pick2d, 1 object: hierarchical with full feedback, hierarchical without feedback, and
# the flat baseline, each for the same wall budget (inline runtime), then each alone on 200 held-out problems.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out}
MINUTES=${MINUTES:-60}
python run.py -m mode=train domain.n_objects=1 feedback=full,none policy=hierarchical,flat budget.minutes="$MINUTES" \
  hydra.sweep.dir="$OUT/pick2d_feedback" hydra.sweep.subdir='${policy.name}_${feedback.name}'
for run in "$OUT"/pick2d_feedback/*/; do
  python run.py mode=eval checkpoint="$run" eval.problems=200 hydra.run.dir="$run/eval"
done
