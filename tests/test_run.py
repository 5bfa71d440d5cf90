"""run.py as a user runs it: bad input gets a named error listing the valid choices, exit code 2, no traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args):
    return subprocess.run([sys.executable, "run.py", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("override,expected", [  # one of each kind; every message is checked in-process (test_config.py)
    ("train.batchsize=3", "batch_size"),  # Hydra's composition error: an unknown key, the section's keys
    ("train.batch_size=-3", "train.batch_size=-3 is not valid; valid: an integer ≥ 1"),  # the schema's check
    ("domain.n_objects=7", "1, 2, 3, 4, 5"),  # the domain's check, when run.py builds it
])
def test_bad_config_values_name_the_valid_choices(override, expected, tmp_path):
    r = run(*override.split(), f"hydra.run.dir={tmp_path}")
    assert r.returncode == 2, r.stderr[-2000:]
    assert "error:" in r.stderr and expected in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr


def test_cfg_job_prints_a_short_config():
    """93 lines today (part2's online settings among them); a policy's own settings show only with that policy."""
    r = run("--cfg", "job")
    assert r.returncode == 0, r.stderr[-2000:]
    assert 40 < len(r.stdout.splitlines()) <= 100, len(r.stdout.splitlines())
    assert "ppo: null" in r.stdout and "ppo:\n    steps: 2048" in run("--cfg", "job", "policy=ppo").stdout


def test_a_run_directory_that_cannot_be_written_or_has_no_room_is_a_named_error_before_training(tmp_path):
    from tamp_ocp.errors import RunDirError
    from tamp_ocp.runtime.run_dir import check_run_dir

    (tmp_path / "a_file").write_text("")
    r = run("mode=train", "budget.iterations=1", f"hydra.run.dir={tmp_path / 'a_file' / 'run'}")
    assert r.returncode == 2 and "error: the run directory" in r.stderr and "Not a directory" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    with pytest.raises(RunDirError, match="MiB free on its disk; a run needs at least"):
        check_run_dir(tmp_path / "run", min_free_bytes=2**62)  # more than any disk holds
    assert check_run_dir(tmp_path / "run") == tmp_path / "run"


def test_a_sweep_job_evaluates_its_snapshots_after_training_as_mode_eval_would(tmp_path):
    """eval.after_training (every sweep job): RUN/progress.json holds each snapshot and the final checkpoint, in training
    order, on the same held-out problems; a snapshot's point is what mode=eval gives on it."""
    import json

    small = ["eval.problems=2", "eval.max_steps=15"]
    r = run("mode=train", "budget.iterations=2", "train.steps_per_iteration=2", "train.snapshot_every_s=0.001", "eval.after_training=true",
            *small, f"hydra.run.dir={tmp_path}")
    assert r.returncode == 0, r.stderr[-2000:]
    points = json.loads((tmp_path / "progress.json").read_text())["points"]
    assert [p["checkpoint"] for p in points] == ["snapshots/policy_it000001.pt", "snapshots/policy_it000002.pt", "checkpoint.pt"]
    assert points[0]["elapsed_s"] < points[1]["elapsed_s"] <= points[2]["elapsed_s"]
    r = run("mode=eval", f"checkpoint={tmp_path / points[0]['checkpoint']}", *small, f"hydra.run.dir={tmp_path / 'eval'}")
    assert r.returncode == 0, r.stderr[-2000:]
    ev = json.loads((tmp_path / "eval" / "eval.json").read_text())
    assert ev["success_rate"] == points[0]["success"] and ev["mean_object_target_distance"] == pytest.approx(points[0]["mean_object_target_distance"])
