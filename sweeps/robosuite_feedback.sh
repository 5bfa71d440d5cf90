#!/usr/bin/env bash
# Learning robosuite PickPlace with one object (cereal): the experiment robosuite_1obj (feedback=full) and the same
# with feedback=none, under the same wall budget, then each policy alone on 100 held-out problems (seeds
# 1000000-1000099), and bench accel on the full run's snapshots. A command-line feedback= overrides the experiment's.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out}
MINUTES=${MINUTES:-40}
python run.py -m +experiment=robosuite_1obj feedback=full,none budget.minutes="$MINUTES" train.snapshot_every_s=600 \
  hydra.sweep.dir="$OUT/rs_feedback" hydra.sweep.subdir='${feedback.name}'
for fb in full none; do
  python run.py mode=eval domain=robosuite checkpoint="$OUT/rs_feedback/$fb" eval.problems=100 hydra.run.dir="$OUT/rs_feedback/$fb/eval"
done
python -m tamp_ocp.bench accel --domain robosuite --objects 1 --problems 8 \
  --checkpoints "$OUT"/rs_feedback/full/snapshots/*.pt "$OUT/rs_feedback/full/checkpoint.pt" --out "$OUT/rs_feedback/bench_accel.json"
