#!/usr/bin/env bash
# Issue 3's comparison on pick2d (inline runtime), as measured: four runs side by side on the same machine for
# the same wall budget — hierarchical with full feedback (1 and 2 objects), hierarchical without feedback and
# the flat baseline (1 object) — then each policy alone on 200 held-out problems.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/pick2d_feedback}
MINUTES=${MINUTES:-55}
train() {  # name, then overrides
  local name=$1; shift
  python run.py mode=train budget.minutes="$MINUTES" train.snapshot_every_s=900 hydra.run.dir="$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
}
mkdir -p "$OUT"
train h1_full domain.n_objects=1 feedback=full policy=hierarchical &
train h1_none domain.n_objects=1 feedback=none policy=hierarchical &
train flat1 domain.n_objects=1 feedback=none policy=flat &
train h2_full domain.n_objects=2 feedback=full policy=hierarchical &
wait
for run in h1_full h1_none flat1; do
  python run.py mode=eval checkpoint="$OUT/$run" eval.problems=200 hydra.run.dir="$OUT/$run/eval"
done
python run.py mode=eval domain.n_objects=2 checkpoint="$OUT/h2_full" eval.problems=200 hydra.run.dir="$OUT/h2_full/eval"
