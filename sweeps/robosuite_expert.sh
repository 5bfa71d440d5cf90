#!/usr/bin/env bash
# The TAMP expert alone on robosuite PickPlace (issue 4's first figure): success by robosuite's _check_success()
# and time to first action, 1 / 2 / 4 objects, 30 random problems each (seeds 100000-100029).
set -euo pipefail
cd "$(dirname "$0")/.."
python -m tamp_ocp.bench tamp --domain robosuite --objects 1 4 2 --problems 30 --out "${OUT:-out}/bench_tamp_robosuite.json"
