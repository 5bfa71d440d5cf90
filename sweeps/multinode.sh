#!/usr/bin/env bash
# A two-node Ray cluster on this machine (a head and a second node, each with its own CPUs), a training run that
# joins it with runtime.address, and, with KILL_AFTER=N, the second node killed (its raylet SIGKILLed) once N rounds
# are in metrics.csv: the actors it held are restarted on the head with their state put back, the run finishes its
# rounds and counts the restarts in metrics.csv (docs/reliability.md#ray-actors-and-nodes).
#   sweeps/multinode.sh out/mn                          # 8 rounds on both nodes
#   KILL_AFTER=2 sweeps/multinode.sh out/mn             # ... and node 2 killed after round 2
#   sweeps/multinode.sh out/mn budget.iterations=30     # further arguments: overrides of the training run
# Each node gets CPUS CPUs (default 3: one node can take every actor once the other is gone). Only this cluster's
# processes are stopped at the end (they all live under its own --temp-dir); `ray stop` would stop every Ray on the
# machine.
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=${1:-out/multinode}
shift $(( $# < 1 ? $# : 1 ))
PORT=${PORT:-6390}
CPUS=${CPUS:-3}
TMP=$(mktemp -d /tmp/ray_multinode.XXXX)
stop_cluster() { pkill -9 -f "$TMP" || true; }
trap stop_cluster EXIT
export RAY_worker_niceness=0
# the GCS's task-event store at the Ray runtime's own bound (GCS_TASK_EVENTS in tamp_ocp/runtime/ray_runtime.py)
export RAY_task_events_max_num_task_in_gcs=${RAY_task_events_max_num_task_in_gcs:-1000}
ray start --head --port="$PORT" --num-cpus="$CPUS" --temp-dir="$TMP" --include-dashboard=false --disable-usage-stats >/dev/null
before=$(pgrep -f "raylet/raylet.*$TMP" | tr '\n' ' ')
ray start --address="127.0.0.1:$PORT" --num-cpus="$CPUS" --temp-dir="$TMP" --disable-usage-stats >/dev/null
node2=$(pgrep -f "raylet/raylet.*$TMP" | grep -vxF -f <(tr ' ' '\n' <<<"$before" | sed '/^$/d') | head -1)
ray status --address="127.0.0.1:$PORT" | sed -n '/Active:/,/Pending:/p'
rm -f "$RUN/metrics.csv"
python run.py mode=train runtime=ray runtime.address="127.0.0.1:$PORT" runtime.round_s=8 budget.minutes=null budget.iterations=8 \
  feedback=full train.checkpoint_every_s=1 hydra.run.dir="$RUN" "$@" &
run=$!
if [[ -n "${KILL_AFTER:-}" ]]; then
  until [[ -f "$RUN/metrics.csv" && $(wc -l <"$RUN/metrics.csv") -gt $KILL_AFTER ]]; do
    kill -0 "$run" 2>/dev/null || break
    sleep 1
  done
  echo "actors on node 2 (raylet $node2): $(ps -o cmd= --ppid "$node2" | grep -o 'ray::_[A-Za-z]*' | sort | uniq -c | xargs)"
  kill -9 "$node2"
  echo "killed node 2 after round $KILL_AFTER"
fi
wait "$run"
tail -1 "$RUN/metrics.csv" | tr ',' '\n' | paste -d= <(head -1 "$RUN/metrics.csv" | tr ',' '\n') - | grep -E '^(round|restarts_|lost_)'
