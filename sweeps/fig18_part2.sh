#!/usr/bin/env bash
# The report's Figure 18 (Part 2) on 2-object pick2d with the scripted labeller (tamp_ocp.workers.labels), as a Hydra
# multirun: none / offline / online / online_classifier under the same budget, each seed in SEEDS; then every job's
# snapshots alone on PROBLEMS held-out problems (bench progress), and the figure (python -m tamp_ocp.report).
#   sweeps/fig18_part2.sh out/fig18                        # 20-minute jobs, seeds 0 and 1
#   MINUTES=5 SEEDS=0 PROBLEMS=20 sweeps/fig18_part2.sh out/fig18_small   # a reduced version
# The offline variant plans from labels of a policy trained beforehand without them (PRE_MINUTES of part2=none), as
# the report's participants labelled videos of such a policy.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: sweeps/fig18_part2.sh OUT_DIR}
MINUTES=${MINUTES:-20}; PRE_MINUTES=${PRE_MINUTES:-$MINUTES}; SEEDS=${SEEDS:-0,1}; PROBLEMS=${PROBLEMS:-50}
SNAPSHOT_S=$(( MINUTES * 60 / 4 ))
if [[ ! -f "$OUT/labels.jsonl" ]]; then
  python run.py +experiment=pick2d_part2 part2=none budget.minutes="$PRE_MINUTES" seed=100 hydra.run.dir="$OUT/pre"
  python run.py mode=eval domain.n_objects=2 checkpoint="$OUT/pre" eval.problems=40 eval.record=40 eval.seed_offset=500000 \
    hydra.run.dir="$OUT/pre/eval"
  python -m tamp_ocp.workers.labels "$OUT/pre/eval/rollouts" --out "$OUT/labels.jsonl"
fi
python run.py -m +experiment=pick2d_part2 part2=none,offline,online,online_classifier seed="$SEEDS" \
  part2.labels="$(realpath "$OUT/labels.jsonl")" budget.minutes="$MINUTES" train.snapshot_every_s="$SNAPSHOT_S" \
  hydra.sweep.dir="$OUT/sweep"
for job in "$OUT"/sweep/*/; do
  [[ -f "$job/progress.json" ]] || python -m tamp_ocp.bench progress --domain pick2d --objects 2 --problems "$PROBLEMS" \
    --seed-offset 1000000 --checkpoints "$job"/snapshots/*.pt "$job/checkpoint.pt" --out "$job/progress.json"
done
python -m tamp_ocp.report "$OUT/sweep" --by part2.name --out "$OUT/fig18"
