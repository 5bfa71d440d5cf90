"""runtime=ray: real actors for the task planner, a motion planner and both trainers, queue and dataset
actors; one round fills D_motion, trains, and writes a checkpoint the evaluator can load."""

import subprocess
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]


def test_one_ray_round_supervises_trains_and_checkpoints(tmp_path):
    r = subprocess.run([sys.executable, "run.py", "mode=train", "runtime=ray", "runtime.num_cpus=2", "runtime.round_s=25",
                        "budget.minutes=0.42", "feedback=motion", f"hydra.run.dir={tmp_path}"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert state["iteration"] == 1 and set(state["trainers"]) == {"task", "motion"}
    assert "supervised_steps=" in r.stdout
    steps = int(r.stdout.split("supervised_steps=")[1].split()[0].rstrip(","))
    assert steps > 0 and (tmp_path / "datasets" / "D_motion").exists()
