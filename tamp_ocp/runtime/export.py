"""A trained run as a shipped model: the policy's published weights and spec alone (no datasets, no optimiser
state), plus a card that says where it came from and what it scored.

    python -m tamp_ocp.runtime.export RUN_DIR models/robosuite_1obj.pt --commit 17cff36 \
        --eval RUN_DIR/eval/eval.json [--eval OTHER_SEEDS/eval.json]

writes ``models/robosuite_1obj.pt`` (``run.py mode=eval checkpoint=`` reads it like a run's checkpoint) and
``models/robosuite_1obj.md``: the experiment's overrides, the commit, the training wall time, iterations and runtime,
the dataset sizes at the end, and each evaluation's success rate, mean remaining distance and seeds.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from omegaconf import OmegaConf

from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.runtime.checkpoints import load_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, write_policy_file
from tamp_ocp.workers import published_weights


def export(run_dir: Path, out: Path, commit: str, evals: list[Path]) -> tuple[Path, Path]:
    """(policy file, card) for the run at ``run_dir``."""
    state = load_checkpoint(run_dir / CHECKPOINT)
    # the run's own keys: not where it ran (hydra.*) nor what it continued (resume=, a path on the training machine)
    overrides = [o for o in OmegaConf.load(run_dir / ".hydra" / "overrides.yaml") if not o.startswith(("hydra.", "resume="))]
    nets = {kind: published_weights(trainer) for kind, trainer in state["trainers"].items()}
    info = {"run": str(run_dir), "commit": commit, "overrides": overrides, "iteration": state.get("iteration"),
            "elapsed_s": state.get("elapsed_s")}
    path = write_policy_file(out, state["policy"], state["spec"], nets, **info)
    with open(run_dir / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    config = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
    lines = [f"# {out.stem}", "", f"A {state['policy']} policy trained by `python run.py {' '.join(overrides)}`.", "",
             "| | |", "|---|---|", f"| commit | `{commit}` |", f"| runtime | `{config.runtime.name}` |",
             f"| training wall time | {float(state.get('elapsed_s', 0.0)) / 60:.1f} min ({state.get('iteration')} iterations) |",
             f"| datasets at the end | D_task {last['D_task']}, D_motion {last['D_motion']}, D_neg {last['D_neg']} rows |",
             f"| file | `{out.name}`, {path.stat().st_size / 1e6:.2f} MB: weights and spec, no datasets |", "", "## Evaluations", "",
             "The policy alone on held-out problems (robosuite's `_check_success()` on robosuite):", "",
             "| problems (seeds) | success | mean remaining distance | command |", "|---|---|---|---|"]
    for e in evals:
        r = json.loads(Path(e).read_text())
        seed0 = int(r["seed_offset"])
        seeds = f"{r['problems']} ({seed0}–{seed0 + r['problems'] - 1})"
        lines.append(f"| {seeds} | {100 * r['success_rate']:.1f} % | {r['mean_object_target_distance']:.3f} m | "
                     f"`python run.py mode=eval {' '.join(overrides)} checkpoint=models/{out.name} eval.problems={r['problems']} "
                     f"eval.seed_offset={seed0}` |")
    card = atomic_write_bytes(out.with_suffix(".md"), ("\n".join(lines) + "\n").encode())
    return path, card


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a run directory (run.py mode=train)")
    parser.add_argument("out", type=Path, help="the model file to write, e.g. models/robosuite_1obj.pt")
    parser.add_argument("--commit", required=True, help="the commit the run was trained at")
    parser.add_argument("--eval", dest="evals", type=Path, nargs="*", default=[], help="eval.json files of this run's policy")
    args = parser.parse_args(argv)
    if not (args.run_dir / CHECKPOINT).is_file() or not (args.run_dir / ".hydra" / "overrides.yaml").is_file():
        raise SystemExit(f"error: {args.run_dir} is not a run directory (it needs {CHECKPOINT} and .hydra/overrides.yaml)")
    path, card = export(args.run_dir, args.out, args.commit, args.evals)
    print(f"wrote {path} and {card}")


if __name__ == "__main__":
    main()
