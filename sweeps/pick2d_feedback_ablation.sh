#!/usr/bin/env bash
# The report's feedback ablation on 1-object pick2d (inline runtime): the hierarchical policy with no feedback,
# motion feedback only (policy-initialised OCPs with the deviation cost), task feedback only (structured
# rollouts) and both, four runs side by side for the same wall budget, then each alone on 200 held-out problems.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/pick2d_feedback_ablation}
MINUTES=${MINUTES:-45}
mkdir -p "$OUT"
for fb in none motion task full; do
  python run.py mode=train domain.n_objects=1 feedback=$fb policy=hierarchical budget.minutes="$MINUTES" \
    hydra.run.dir="$OUT/h1_$fb" > "$OUT/h1_$fb.log" 2>&1 &
done
wait
evaluate() {
  python run.py mode=eval domain.n_objects=1 checkpoint="$OUT/$1" eval.problems=200 hydra.run.dir="$OUT/$1/eval" > "$OUT/$1_eval.log" 2>&1
}
evaluate h1_none & evaluate h1_motion & wait
evaluate h1_task & evaluate h1_full & wait
grep -h "eval:" "$OUT"/*_eval.log
