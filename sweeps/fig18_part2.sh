#!/usr/bin/env bash
# The report's Figure 18 (Part 2) on 2-object pick2d with the scripted labeller (tamp_ocp.workers.labels):
# 1. a policy trained without Part 2 (PRE_MINUTES), 40 of its episodes saved and labelled by the scripted person
#    (the offline variant's labels, as the report's participants labelled videos of such a policy);
# 2. the Hydra sweep conf/sweep/fig18_part2.yaml (SMALL=1: fig18_part2_small): none / offline / online /
#    online_classifier under the same budget, each job evaluating its snapshots afterwards (progress.json);
# 3. the figure: python -m tamp_ocp.report.
#   sweeps/fig18_part2.sh out/fig18
#   SMALL=1 PRE_MINUTES=5 sweeps/fig18_part2.sh out/fig18_small
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: sweeps/fig18_part2.sh OUT_DIR}
SWEEP=fig18_part2${SMALL:+_small}
if [[ ! -f "$OUT/labels.jsonl" ]]; then
  python run.py +experiment=pick2d_part2 part2=none budget.minutes="${PRE_MINUTES:-20}" seed=100 hydra.run.dir="$OUT/pre"
  python run.py mode=eval domain.n_objects=2 checkpoint="$OUT/pre" eval.problems=40 eval.record=40 eval.seed_offset=500000 \
    hydra.run.dir="$OUT/pre/eval"
  python -m tamp_ocp.workers.labels "$OUT/pre/eval/rollouts" --out "$OUT/labels.jsonl"
fi
python run.py -m +sweep="$SWEEP" part2.labels="$(realpath "$OUT/labels.jsonl")" hydra.sweep.dir="$OUT/sweep"
python -m tamp_ocp.report "$OUT/sweep" --by part2.name --out "$OUT/fig18" --title "Part 2 on 2-object pick2d ($SWEEP)"
