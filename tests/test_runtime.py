"""Kill a training run with SIGKILL after a checkpoint, resume it: it continues from the checkpoint and keeps
every dataset row written before it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tamp_ocp.data import Dataset
from tamp_ocp.runtime import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def train(run_dir, *extra):
    return [sys.executable, "run.py", "mode=train", "domain.n_objects=1", "train.steps_per_iteration=2", "train.batch_size=8",
            "train.checkpoint_every_s=0", f"hydra.run.dir={run_dir}", *extra]


def test_resume_after_sigkill_loses_no_checkpointed_rows(tmp_path):
    run_dir = tmp_path / "run"
    log = open(tmp_path / "train.log", "w")
    proc = subprocess.Popen(train(run_dir, "budget.minutes=5"), cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    ckpt = run_dir / "checkpoint.pt"
    deadline = time.time() + 120
    while time.time() < deadline:
        assert proc.poll() is None, (tmp_path / "train.log").read_text()[-3000:]  # the run died on its own
        if ckpt.exists():
            state = load_checkpoint(ckpt)
            if state["iteration"] >= 2:
                break
        time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    state = load_checkpoint(ckpt)  # the checkpoint is whole: written atomically
    saved = {name: len(Dataset(name).load(run_dir / "datasets")) for name in ("D_task", "D_motion")}
    assert state["iteration"] >= 2 and saved["D_motion"] > 0
    r = subprocess.run(train(run_dir, f"resume={run_dir}", f"budget.iterations={state['iteration'] + 1}", "budget.minutes=null"),
                       cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"resumed from {run_dir} at iteration" in r.stdout
    after = load_checkpoint(ckpt)
    assert after["iteration"] == state["iteration"] + 1
    for name, n in saved.items():
        assert len(Dataset(name).load(run_dir / "datasets")) >= n
    assert after["trainers"]["motion"]["steps"] > state["trainers"]["motion"]["steps"]


def test_the_same_seed_gives_the_same_metrics_and_weights(tmp_path):
    """runtime=inline is reproducible for a seed: two runs side by side in fresh processes write the same metrics.csv (but for
    its wall-clock columns) and the same weights. The time limits (a solve's, a QP's, the task planner's) are lifted:
    they are what the code does by the clock, and with them two runs at nice 19 beside two training runs parted.
    (In one process a second run differs by ~1e-7: qpOASES hot-starts from the first run's last QPs.)"""
    import csv

    import torch

    clock = {"elapsed_s", "refine_s_per_step"}
    unlimited = ["++ocp.options.max_time_s=1e6", "++ocp.options.qp_max_time_s=1e6", "++planner.options.timeout_s=1e6"]
    errs = [open(tmp_path / f"run{k}.err", "w") for k in range(2)]
    procs = [subprocess.Popen(train(tmp_path / f"run{k}", "seed=3", "feedback=full", "budget.iterations=3", "budget.minutes=null", *unlimited),
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err) for k, err in enumerate(errs)]  # side by side
    runs = []
    for k, (proc, err) in enumerate(zip(procs, errs)):
        code = proc.wait(timeout=600)
        err.close()
        assert code == 0, (tmp_path / f"run{k}.err").read_text()[-2000:]
        rows = [{c: v for c, v in row.items() if c not in clock} for row in csv.DictReader(open(tmp_path / f"run{k}" / "metrics.csv"))]
        runs.append((rows, load_checkpoint(tmp_path / f"run{k}" / "checkpoint.pt")["trainers"]))
    (rows0, nets0), (rows1, nets1) = runs
    assert len(rows0) == 3
    for a, b in zip(rows0, rows1):
        assert a == b, {k: (a[k], b[k]) for k in a if a[k] != b[k]}
    assert int(rows0[-1]["D_motion"]) > 0 and int(rows0[-1]["rollouts"]) > 0  # it planned, rolled out and trained
    for kind in ("task", "motion"):
        assert all(torch.equal(w, nets1[kind]["net"][n]) for n, w in nets0[kind]["net"].items()), kind
