"""bench learn as a user runs it: its evaluation is the one ``run.py mode=eval`` gives on the run's checkpoint."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_learn_evaluates_the_trained_checkpoint_on_the_held_out_seeds(tmp_path):
    small = ["train.steps_per_iteration=2", "eval.max_steps=15", "train.checkpoint_every_s=1000"]
    out = tmp_path / "bench_learn.json"
    subprocess.run([sys.executable, "-m", "tamp_ocp.bench", "learn", "--objects", "1", "--iterations", "2", "--problems", "2",
                    "--run-dir", str(tmp_path / "runs"), "--out", str(out), "--set", *small], cwd=ROOT, check=True, timeout=300,
                   capture_output=True)
    run = json.loads(out.read_text())["runs"][0]
    assert run["train"]["iteration"] == 2 and run["eval"]["problems"] == 2
    subprocess.run([sys.executable, "run.py", "mode=eval", f"checkpoint={run['run_dir']}", "eval.problems=2", "eval.max_steps=15",
                    f"hydra.run.dir={tmp_path / 'eval'}"], cwd=ROOT, check=True, timeout=300, capture_output=True)
    independent = json.loads((tmp_path / "eval" / "eval.json").read_text())
    for key in ("success_rate", "mean_object_target_distance", "mean_steps", "failed_seeds"):
        assert run["eval"][key] == independent[key], key
    # 15 steps cannot finish a pick and place: both held-out problems (eval.seed_offset onwards) are failures
    assert independent["success_rate"] == 0 and independent["failed_seeds"] == [1000000, 1000001]
