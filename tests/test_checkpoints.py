"""Checkpoints load without running code: a pickle that names a function is refused before it is unpickled, a
damaged or foreign file gets a named error, and what the runtimes write (Q_task's items included) loads whole."""

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tamp_ocp.domains.pick2d import Pick2DProblem
from tamp_ocp.domains.robosuite.sampler import RobosuiteProblem
from tamp_ocp.errors import CheckpointError
from tamp_ocp.runtime import load_checkpoint
from tamp_ocp.runtime.inline import write_policy_file
from tamp_ocp.task.symbolic import Atom
from tamp_ocp.workers.planning import ProblemItem

ROOT = Path(__file__).resolve().parents[1]


class Payload:
    """What a hostile checkpoint holds: unpickling it calls os.system."""

    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        return os.system, (self.command,)


def hostile_checkpoint(tmp_path) -> tuple[Path, Path]:
    marker = tmp_path / "the_payload_ran"
    path = tmp_path / "hostile.pt"
    torch.save({"spec": {}, "trainers": {}, "x": Payload(f"touch {marker}")}, path)
    return path, marker


def test_a_checkpoint_whose_pickle_would_run_code_is_refused_before_it_runs(tmp_path):
    path, marker = hostile_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match="system") as err:
        load_checkpoint(path)
    assert "refused" in str(err.value) and not marker.exists()
    torch.load(path, weights_only=False)  # the control: an unsafe load does run it
    assert marker.exists()


def test_mode_eval_refuses_a_hostile_checkpoint_with_a_named_error(tmp_path):
    path, marker = hostile_checkpoint(tmp_path)
    r = subprocess.run([sys.executable, "run.py", "mode=eval", f"checkpoint={path}", "eval.problems=1", f"hydra.run.dir={tmp_path / 'eval'}"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "error:" in r.stderr and "refused" in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and not marker.exists()


def test_mode_eval_refuses_a_model_trained_on_other_inputs_with_a_named_error(tmp_path):
    """The 1-object model on 2 objects: the fields that differ are named, nothing is evaluated."""
    r = subprocess.run([sys.executable, "run.py", "mode=eval", "+experiment=robosuite_2obj", f"checkpoint={ROOT / 'models' / 'robosuite_1obj.pt'}",
                        "eval.problems=1", f"hydra.run.dir={tmp_path / 'eval'}"], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert r.returncode == 2 and "error: the checkpoint's policy was trained on other inputs" in r.stderr and "obs_dim" in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and not (tmp_path / "eval" / "eval.json").exists()


def test_a_resume_from_a_damaged_checkpoint_is_a_named_error(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "checkpoint.pt").write_bytes(b"\x00" * 100)
    r = subprocess.run([sys.executable, "run.py", "mode=train", f"resume={tmp_path / 'old'}", "budget.iterations=1",
                        f"hydra.run.dir={tmp_path / 'new'}"], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert r.returncode == 2 and "error:" in r.stderr and "not a torch checkpoint" in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and (tmp_path / "old" / "checkpoint.pt").read_bytes() == b"\x00" * 100


def test_damaged_and_foreign_files_get_named_errors(tmp_path):
    good = write_policy_file(tmp_path / "good.pt", "hierarchical", {"obs_dim": 3}, {"task": {"w": torch.ones(2, 2)}})
    cases = {"missing.pt": (None, "does not exist"),
             "random.pt": (np.random.default_rng(0).bytes(4096), "not a torch checkpoint"),
             "truncated.pt": (good.read_bytes()[: good.stat().st_size // 2], "not a torch checkpoint"),
             "text.pt": (b"not a checkpoint\n", "not a torch checkpoint")}
    buf = io.BytesIO()
    torch.save(torch.zeros(3), buf)
    cases["tensor.pt"] = (buf.getvalue(), "not a tamp_ocp checkpoint")
    for name, (data, expected) in cases.items():
        if data is not None:
            (tmp_path / name).write_bytes(data)
        with pytest.raises(CheckpointError, match=expected):
            load_checkpoint(tmp_path / name)
    assert torch.equal(load_checkpoint(good)["trainers"]["task"]["net"]["w"], torch.ones(2, 2))


def test_q_task_items_of_both_domains_load_whole(tmp_path):
    items = [ProblemItem(Pick2DProblem(np.array([0.0, -4.0, 0.3]), np.array([[3.0, -6.0]]), np.array([2]), seed=7),
                         frozenset({Atom("blocked", ("obj0", "target2"))}), "failure", priority=1.0, failures=1),
             ProblemItem(RobosuiteProblem(("cereal",), np.zeros(7), np.ones((1, 2)), np.array([0.3]), sim_state=np.arange(5.0)),
                         origin="rollout", priority=np.float64(0.25))]
    state = {"spec": {"obs_dim": 3}, "trainers": {}, "q_task": [(-1.0, 0, items[0]), (-0.25, 1, items[1])],
             "sampler_rng": np.random.default_rng(3).bit_generator.state}
    torch.save(state, tmp_path / "checkpoint.pt")
    loaded = load_checkpoint(tmp_path / "checkpoint.pt")
    (_, _, a), (_, _, b) = loaded["q_task"]
    assert a.facts == items[0].facts and a.origin == "failure" and a.failures == 1
    assert np.array_equal(a.problem.objects, items[0].problem.objects) and a.problem.seed == 7
    assert b.problem.names == ("cereal",) and np.array_equal(b.problem.sim_state, np.arange(5.0)) and b.priority == 0.25
    assert loaded["sampler_rng"] == state["sampler_rng"]
