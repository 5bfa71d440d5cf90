#!/usr/bin/env bash
# Learning robosuite PickPlace: an experiment (robosuite_1obj by default, feedback=full) and the same with
# feedback=none, side by side (two inline runs started together: one core each on a 2-core machine) under the same
# wall budget; then each policy alone on held-out problems (seeds 1000000 onwards, two evaluations at a time), and
# for one object bench accel on the full run's snapshots.
#   OUT=out/rs_feedback MINUTES=40 sweeps/robosuite_feedback.sh
#   EXPERIMENT=robosuite_2obj MINUTES=90 PROBLEMS=100 sweeps/robosuite_feedback.sh
# EXTRA adds overrides to both runs. conf/sweep/fig8_robosuite_feedback is the Hydra multirun of all four feedback
# variants with seeds (one job after another unless a launcher runs them in parallel).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/rs_feedback}
EXPERIMENT=${EXPERIMENT:-robosuite_1obj}
MINUTES=${MINUTES:-40}
PROBLEMS=${PROBLEMS:-100}
EXTRA=${EXTRA:-}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
mkdir -p "$OUT"
pids=()
for fb in full none; do
  # shellcheck disable=SC2086  # the overrides are words
  python run.py +experiment="$EXPERIMENT" feedback=$fb budget.minutes="$MINUTES" train.snapshot_every_s=600 \
    hydra.run.dir="$OUT/$fb" $EXTRA > "$OUT/$fb.log" 2>&1 &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid"; done
pids=()
for fb in full none; do
  # shellcheck disable=SC2086
  python run.py mode=eval +experiment="$EXPERIMENT" checkpoint="$OUT/$fb" eval.problems="$PROBLEMS" \
    eval.seed_offset=1000000 hydra.run.dir="$OUT/$fb/eval" $EXTRA > "$OUT/$fb.eval.log" 2>&1 &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid"; done
if [[ "$EXPERIMENT" == robosuite_1obj ]]; then
  python -m tamp_ocp.bench accel --domain robosuite --objects 1 --problems 10 \
    --checkpoints "$OUT"/full/snapshots/*.pt "$OUT/full/checkpoint.pt" --out "$OUT/bench_accel.json"
fi
