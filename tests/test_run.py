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
    ("policy.task_lr=-1e-3", "a learning rate > 0"),
    ("train.ema_decay=1.0", "train.ema_decay=1.0 is not valid; valid: a decay in [0, 1)"),
    ("train.planner_label_ties=equal", "valid: followed, planner"),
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


def test_a_removed_domain_option_is_dropped_while_off_and_refused_when_set():
    """pick2d's removed observation options (config.RETIRED_DOMAIN_KEYS), as a past run's config carries them: off,
    the domain builds as without them; set, a named error."""
    from tamp_ocp.config import build_domain
    from tamp_ocp.errors import ConfigError

    off = {"name": "pick2d", "n_objects": 2, "predicate_inputs": False, "motion_fine_inputs": None, "task_inputs": None}
    assert build_domain({"domain": off}).policy_spec() == build_domain({"domain": {"name": "pick2d", "n_objects": 2}}).policy_spec()
    for key, value in (("predicate_inputs", True), ("motion_fine_inputs", {"lidar": 1.0}), ("task_inputs", ["goal"])):
        with pytest.raises(ConfigError, match=f"domain.{key}=.*the option was removed"):
            build_domain({"domain": {**off, key: value}})
