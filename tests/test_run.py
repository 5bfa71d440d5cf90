"""run.py as a user runs it: bad input gets a named error listing the valid choices."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*overrides, tmp_path):
    return subprocess.run([sys.executable, "run.py", f"hydra.run.dir={tmp_path}", *overrides], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("override,expected", [
    ("domain.n_objects=7", "1, 2, 3, 4, 5"),
    ("mode=fly", "plan"),
    ("domain.name=pick3d", "pick2d"),
    ("planner.search=bfs", "lama-first"),
    ("+ocp.options.trust=2", "trust_radius"),
    ("train.final_fit_minutes=1.0", "< budget.minutes (1.0)"),  # the default budget is 1 min: nothing would plan
    ("policy.task_lr=-1e-3", "a learning rate > 0"),
    ("train.ema_decay=1.0", "train.ema_decay=1.0 is not valid; valid: a decay in [0, 1)"),
    ("train.lr_decay_start=1.0", "train.lr_decay_start=1.0 is not valid; valid: a fraction of the budget in [0, 1)"),
    ("train.lr_final_scale=2", "a factor in [0, 1]"),
    ("train.final_fit_fresh_task=true", "give train.final_fit_minutes=N too"),
    ("train.stall_steps=1", "a whole number of control steps >= 2"),
    ("train.shove_measure=closed", "valid: open_fingers or unheld"),
    ("train.planner_label_ties=equal", "valid: followed, planner"),
    ("train.planner_label_negatives=some", "valid: drop, keep"),
    ("policy=flat feedback=full", "valid: none while policy=flat"),
    ("mode=eval eval.switch_margin=-1", "valid: a number of nats ≥ 0"),
    ("policy.task_members=0", "valid: an integer ≥ 1"),
])
def test_bad_config_values_name_the_valid_choices(override, expected, tmp_path):
    r = run(*override.split(), tmp_path=tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "error:" in r.stderr and expected in r.stderr


def test_unknown_config_group_option_lists_the_available_ones(tmp_path):
    r = run("domain=pick3d", tmp_path=tmp_path)
    assert r.returncode != 0 and "pick2d" in r.stderr
