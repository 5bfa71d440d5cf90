#!/usr/bin/env bash
# Issue 3's comparison on pick2d (inline runtime), as measured: five runs side by side on the same machine for
# the same wall budget — hierarchical with full feedback and without (1 and 2 objects) and the flat baseline
# (1 object) — then each policy alone on 200 held-out problems.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/pick2d_feedback}
MINUTES=${MINUTES:-50}
train() {  # name, then overrides
  local name=$1; shift
  python run.py mode=train budget.minutes="$MINUTES" train.snapshot_every_s=900 hydra.run.dir="$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
}
mkdir -p "$OUT"
train h1_full domain.n_objects=1 feedback=full policy=hierarchical &
train h1_none domain.n_objects=1 feedback=none policy=hierarchical &
train flat1 domain.n_objects=1 feedback=none policy=flat &
train h2_full domain.n_objects=2 feedback=full policy=hierarchical &
train h2_none domain.n_objects=2 feedback=none policy=hierarchical &
wait
evaluate() {  # run, objects
  python run.py mode=eval domain.n_objects="$2" checkpoint="$OUT/$1" eval.problems=200 hydra.run.dir="$OUT/$1/eval" > "$OUT/$1_eval.log" 2>&1
}
evaluate h1_full 1 & evaluate h1_none 1 & wait
evaluate flat1 1 & evaluate h2_full 2 & wait
evaluate h2_none 2
