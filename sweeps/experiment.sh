#!/usr/bin/env bash
# One named experiment (conf/experiment/NAME.yaml), then its policy alone on the held-out problems (seeds 1000000-;
# 200 on pick2d, 100 on robosuite) and, on pick2d, on the 600 validation problems (seeds 3000000-3000599): the
# figures of docs/results.md.
#   sweeps/experiment.sh pick2d_2obj out/e2                  # -> out/e2/eval/eval.json, out/e2/validation/eval.json
#   sweeps/experiment.sh pick2d_2obj out/t2 budget.minutes=10  # further arguments: overrides of the training run
# SNAPSHOT_S sets train.snapshot_every_s (900: snapshots after 15, 30 and 45 minutes of an hour).
set -euo pipefail
cd "$(dirname "$0")/.."
NAME=${1:?usage: sweeps/experiment.sh NAME [RUN_DIR] [OVERRIDES...]}
RUN=${2:-out/$NAME}
shift $(( $# < 2 ? $# : 2 ))
case "$NAME" in
  pick2d_1obj|pick2d_2obj|pick2d_5obj) problems=200; validation=600 ;;
  robosuite_1obj|robosuite_4obj) problems=100; validation=0 ;;
  *) echo "unknown experiment $NAME; known: pick2d_1obj pick2d_2obj pick2d_5obj robosuite_1obj robosuite_4obj" >&2
     exit 2 ;;
esac
domain=${NAME%%_*}
objects=${NAME#*_}; objects=${objects%obj}
python run.py +experiment="$NAME" train.snapshot_every_s="${SNAPSHOT_S:-900}" hydra.run.dir="$RUN" "$@"
python run.py mode=eval domain="$domain" domain.n_objects="$objects" checkpoint="$RUN" eval.problems="$problems" \
  hydra.run.dir="$RUN/eval"
if (( validation > 0 )); then
  python run.py mode=eval domain="$domain" domain.n_objects="$objects" checkpoint="$RUN" eval.problems="$validation" \
    eval.seed_offset=3000000 hydra.run.dir="$RUN/validation"
fi
grep -H '"success_rate"' "$RUN"/eval/eval.json "$RUN"/validation/eval.json 2>/dev/null || true
