"""``python -m viz PATH [--host H] [--port P]``: play the TAMP run in PATH (its ``trajectory.npz`` or the folder with
``result.json``) on http://H:P (default 127.0.0.1:8080, this machine only; ``--host 0.0.0.0`` serves the network).

    python run.py mode=plan domain=robosuite seed=3 hydra.run.dir=out/plan3
    python -m viz out/plan3
    python -m viz out/t1                          # a training run: its metrics, refreshed as it trains
    python -m viz models/robosuite_1obj.pt --seed 1000003   # a policy alone on one held-out problem
    python run.py mode=eval checkpoint=models/robosuite_1obj.pt eval.problems=20 eval.record=20 hydra.run.dir=out/e
    python -m viz --label out/e/rollouts          # appends to out/e/labels.jsonl
    python run.py part2=online feedback=full hydra.run.dir=out/p2 &
    python -m viz --label out/p2                  # online: the run's rollouts as it trains; labels to out/p2/labels.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m viz", description=__doc__.splitlines()[0])
    ap.add_argument("path", help="a trajectory.npz, the folder holding it and result.json, a training run directory (metrics.csv), "
                    "or a policy file (.pt: a shipped model, a snapshot, a checkpoint.pt)")
    ap.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this machine only)")
    ap.add_argument("--port", type=int, default=8080, help="port (0: any free one)")
    ap.add_argument("--label", action="store_true", help="label policy rollouts: PATH is a folder of saved ones (run.py mode=eval "
                    "eval.record=K), or a run training with part2=online (its rollouts as it writes them)")
    ap.add_argument("--seed", type=int, default=1000000, help="a policy file (.pt): the problem it is rolled out on")
    ap.add_argument("--labels", default=None, help="the labels file to append to (default: labels.jsonl beside PATH)")
    args = ap.parse_args(argv)

    from pathlib import Path

    from tamp_ocp.errors import TampOcpError
    from viz import Labeller, RunViewer, Viewer, load_recording

    try:
        if args.label and (Path(args.path) / "metrics.csv").is_file():  # online: a run training with part2=online
            from tamp_ocp.workers.part2 import LABELS_FILE, LIVE

            labels = args.labels or Path(args.path) / LABELS_FILE  # the file the run reads as Q_label
            viewer = Labeller(Path(args.path) / "rollouts" / LIVE, labels, host=args.host, port=args.port, follow=True)
        elif args.label:
            labels = args.labels or Path(args.path).resolve().parent / "labels.jsonl"
            viewer = Labeller(args.path, labels, host=args.host, port=args.port)
        elif Path(args.path).suffix == ".pt":  # a shipped model, a snapshot or a checkpoint.pt: the policy alone
            from viz.policy import policy_recording

            print(f"rolling the policy in {args.path} out on problem {args.seed}", flush=True)
            viewer = Viewer(policy_recording(args.path, args.seed), host=args.host, port=args.port)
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
