#!/usr/bin/env bash
# Issue 3's comparison on pick2d (inline runtime): the runs named in RUNS side by side on the same machine for the
# same wall budget, then each policy alone on 200 held-out problems (two evaluations at a time).
#   h1_full / h2_full   hierarchical, full feedback, 1 / 2 objects
#   h1_none / h2_none   hierarchical, no feedback (behaviour cloning of the planner), 1 / 2 objects
#   flat1 / flat2       the flat baseline, no feedback, 1 / 2 objects
# The inline runtime is one process on one core: two runs side by side each have a core of this 2-core machine.
#   RUNS="h1_full h2_full" MINUTES=60 OUT=out/cmp sweeps/pick2d_feedback.sh
# EXTRA adds overrides to every run, e.g. EXTRA="train.extensions.ema_decay=0.999".
# These are the plain inline comparisons; the named Ray runs of docs/results.md are sweeps/experiment.sh NAME.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/pick2d_feedback}
MINUTES=${MINUTES:-60}
RUNS=${RUNS:-"h1_full h2_full"}
EXTRA=${EXTRA:-}
declare -A OVERRIDES=(
  [h1_full]="domain.n_objects=1 feedback=full policy=hierarchical"
  [h2_full]="domain.n_objects=2 feedback=full policy=hierarchical"
  [h1_none]="domain.n_objects=1 feedback=none policy=hierarchical"
  [h2_none]="domain.n_objects=2 feedback=none policy=hierarchical"
  [flat1]="domain.n_objects=1 feedback=none policy=flat"
  [flat2]="domain.n_objects=2 feedback=none policy=flat"
)
mkdir -p "$OUT"
for name in $RUNS; do
  [[ -n "${OVERRIDES[$name]:-}" ]] || { echo "unknown run $name; known: ${!OVERRIDES[*]}" >&2; exit 2; }
  # shellcheck disable=SC2086  # the overrides are words
  python run.py mode=train budget.minutes="$MINUTES" train.snapshot_every_s=900 hydra.run.dir="$OUT/$name" \
    ${OVERRIDES[$name]} $EXTRA > "$OUT/$name.log" 2>&1 &
done
wait
set -- $RUNS
while (( $# )); do
  for name in "${@:1:2}"; do
    objects=${OVERRIDES[$name]#domain.n_objects=}; objects=${objects%% *}
    python run.py mode=eval domain.n_objects="$objects" checkpoint="$OUT/$name" eval.problems=200 \
      hydra.run.dir="$OUT/$name/eval" > "$OUT/${name}_eval.log" 2>&1 &
  done
  wait
  shift $(( $# < 2 ? $# : 2 ))
done
