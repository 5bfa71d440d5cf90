"""``python -m viz PATH [--host H] [--port P]``: play the TAMP run in PATH (its ``trajectory.npz`` or the folder with
``result.json``) on http://H:P (default 127.0.0.1:8080, this machine only; ``--host 0.0.0.0`` serves the network).

    python run.py mode=plan domain=robosuite seed=3 hydra.run.dir=out/plan3
    python -m viz out/plan3
    python -m viz out/t1                          # a training run: its metrics, refreshed as it trains
    python run.py mode=eval checkpoint=models/robosuite_1obj.pt eval.problems=20 eval.record=20 hydra.run.dir=out/e
    python -m viz --label out/e/rollouts          # appends to out/e/labels.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m viz", description=__doc__.splitlines()[0])
    ap.add_argument("path", help="a trajectory.npz, the folder holding it and result.json, or a training run directory (metrics.csv)")
    ap.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this machine only)")
    ap.add_argument("--port", type=int, default=8080, help="port (0: any free one)")
    ap.add_argument("--label", action="store_true", help="PATH is a folder of saved policy rollouts (run.py mode=eval eval.record=K): label them")
    ap.add_argument("--labels", default=None, help="the labels file to append to (default: labels.jsonl beside PATH)")
    args = ap.parse_args(argv)

    from pathlib import Path

    from tamp_ocp.errors import TampOcpError
    from viz import Labeller, RunViewer, Viewer, load_recording

    try:
        if args.label:
            labels = args.labels or Path(args.path).resolve().parent / "labels.jsonl"
            viewer = Labeller(args.path, labels, host=args.host, port=args.port)
        elif (Path(args.path) / "metrics.csv").is_file():  # a training run directory
            viewer = RunViewer(args.path, host=args.host, port=args.port)
        else:
            viewer = Viewer(load_recording(args.path), host=args.host, port=args.port)
    except TampOcpError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    where = "this machine only; --host 0.0.0.0 serves the network" if args.host in ("127.0.0.1", "localhost") else f"every client that reaches {args.host}"
    print(f"viewer on {viewer.url} ({where}; Ctrl-C stops it)", flush=True)
    done = getattr(viewer, "done", None)  # the labeller stops on q or after its last rollout
    try:
        while done is None or not done.is_set():
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    viewer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
