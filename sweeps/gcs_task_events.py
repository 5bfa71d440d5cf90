"""Ray's GCS memory against the number of small actor calls, its task-event store at Ray's default bound and at the
Ray runtime's (GCS_TASK_EVENTS), one after the other: the cause of the GCS growth in the soak
(docs/reliability.md#long-runs).

    python sweeps/gcs_task_events.py --calls 20000 --out gcs_task_events.json    # about 15 minutes on a loaded 2-core machine
"""

import argparse
import json
import os
import subprocess
import sys
import time

import ray

from tamp_ocp.runtime.ray_runtime import GCS_TASK_EVENTS


def pids() -> set[int]:
    return {int(d) for d in os.listdir("/proc") if d.isdigit()}


def cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(round(int(line.split()[1]) / 1024, 1) for line in f if line.startswith("VmRSS"))


def measure(bound: int | None, calls: int, samples: int = 8) -> list[dict]:
    """GCS resident memory every calls/samples calls of one small actor method (bound None: Ray's default)."""
    before = pids()
    config = {} if bound is None else {"_system_config": {"task_events_max_num_task_in_gcs": bound}}
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False, **config)
    try:
        gcs = next(p for p in pids() - before if "gcs_server" in cmdline(p))

        @ray.remote(num_cpus=0)
        class Echo:
            def f(self, x):
                return x

        echo = Echo.remote()
        ray.get(echo.f.remote(0))
        rows, t0 = [], time.time()
        for k in range(calls + 1):
            if k % max(calls // samples, 1) == 0:
                rows.append({"calls": k, "gcs_rss_mib": rss_mib(gcs), "s": round(time.time() - t0, 1)})
                print(f"bound {bound or 'default'}: {rows[-1]}", flush=True)
            ray.get(echo.f.remote(k))
        return rows
    finally:
        ray.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--bound", type=int, default=None, help="measure one bound only (0: Ray's default), in this process")
    parser.add_argument("--out", default="gcs_task_events.json")
    args = parser.parse_args()
    if args.bound is not None:
        json.dump(measure(args.bound or None, args.calls), sys.stdout)
        return
    result = {}
    for bound in (0, GCS_TASK_EVENTS):  # each in its own process: one Ray cluster per process
        out = subprocess.run([sys.executable, __file__, "--calls", str(args.calls), "--bound", str(bound)], capture_output=True, text=True, check=True)
        result["default" if bound == 0 else str(bound)] = json.loads(out.stdout.splitlines()[-1])
    for name, rows in result.items():
        per_k = (rows[-1]["gcs_rss_mib"] - rows[1]["gcs_rss_mib"]) / max(rows[-1]["calls"] - rows[1]["calls"], 1) * 1000
        print(f"task events bound {name}: GCS {rows[0]['gcs_rss_mib']} → {rows[-1]['gcs_rss_mib']} MiB over {rows[-1]['calls']} calls "
              f"({per_k:.2f} MiB per 1000 calls after the first sample)")
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
