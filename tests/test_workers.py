"""Workers: queue order and capacity, policy rollouts leave the simulator untouched, one tiny inline training
iteration writes D_task and D_motion and trains."""

import numpy as np
import pytest
import torch

from tamp_ocp.config import load_config
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import Pick2DProblem
from tamp_ocp.runtime import InlineRuntime, load_checkpoint
from tamp_ocp.tamp import TampExpert
from tamp_ocp.task import FastDownwardPlanner
from tamp_ocp.workers import ORIGINS, PriorityQueue, QueueFull, policy_rollout

HORIZONS = {"moveto_and_grasp": 10, "transfer": 10, "place_and_retreat": 7}


def test_queue_respects_priority_and_never_drops():
    q = PriorityQueue("Q_task", capacity=5)
    for i, p in enumerate([0.0, 2.0, 1.0, 2.0, 0.5]):
        q.push(f"item{i}", p)
    with pytest.raises(QueueFull, match="Q_task"):
        q.push("one too many", 9.0)
    assert len(q) == 5
    assert [q.pop() for _ in range(5)] == ["item1", "item3", "item2", "item4", "item0"]  # ties keep arrival order
    assert q.pop() is None


def test_queue_serves_ties_newest_first_when_asked_and_continues_arrivals_after_a_restore():
    """ties='newest': equal priorities last in, first out, a higher priority still first; after a checkpoint's
    restore a new item arrives after the restored ones in either order (it used to reuse arrival 0)."""
    q = PriorityQueue("Q_task", ties="newest")
    for name, p in [("a", 0.5), ("b", 0.5), ("urgent", 1.0), ("c", 0.5)]:
        q.push(name, p)
    assert [q.pop() for _ in range(4)] == ["urgent", "c", "b", "a"]
    for ties, expected in [("oldest", ["a", "b", "new"]), ("newest", ["new", "b", "a"])]:
        q = PriorityQueue("Q_task", ties=ties)
        q.push("a", 0.5), q.push("b", 0.5)
        restored = PriorityQueue("Q_task", ties=ties)
        restored.restore(q.entries())
        restored.push("new", 0.5)
        assert [restored.pop() for _ in range(3)] == expected
    with pytest.raises(ValueError, match="ties"):
        PriorityQueue("Q_task", ties="random")


def test_policy_rollout_restores_the_simulator():
    domain = make_domain("pick2d", n_objects=1)
    sim = domain.make_sim()
    domain.reset(sim, Pick2DProblem(np.array([0.0, -4.0, 0.3]), np.array([[3.0, -6.0]]), np.array([2])))
    before = sim.state()
    tau = policy_rollout(domain, sim, lambda obs, labels: torch.tensor([[2.0, 1.0, 0.5, -1.0]]), "moveto_and_grasp(obj0)", 5)
    after = sim.state()
    assert tau.shape == (6, 4) and tau[-1, 0] > tau[0, 0] + 0.5  # the rollout moved the robot...
    assert np.allclose(after.robot, before.robot) and np.allclose(after.objects, before.objects)  # ...then was undone


class NearProblems:
    """Problems where every action fits in ≤ 10 knots (robot just below its object, object below its target)."""

    def __init__(self, domain):
        self.domain = domain

    def __call__(self, seed):
        rng = np.random.default_rng(seed)
        t = int(rng.integers(8))
        x = self.domain.layout.targets[t][0]
        return Pick2DProblem(np.array([x, -2.2, np.pi / 2]), np.array([[x, 0.2]]), np.array([t]), seed=int(seed))


SMALL = ["train.steps_per_iteration=3", "train.batch_size=16", "train.p_new=1.0", "rollouts.max_steps=20", "runtime.rollout_every=1"]


def near_runtime(out_dir, *overrides) -> InlineRuntime:
    """A tiny inline runtime on :class:`NearProblems` (1 object, horizons ≤ 10), with config ``overrides``."""
    domain = make_domain("pick2d", n_objects=1, horizons=HORIZONS)
    domain.sample_problem = NearProblems(domain)
    return InlineRuntime(domain, TampExpert(domain, FastDownwardPlanner(timeout_s=20)), out_dir, load_config([*SMALL, *overrides]))


@pytest.mark.parametrize("feedback", ["none", "motion", "full"])
def test_one_inline_iteration_writes_datasets_and_trains(feedback, tmp_path):
    rt = near_runtime(tmp_path, f"feedback={feedback}")
    before = {k: [p.detach().clone() for p in t.net.parameters()] for k, t in rt.trainers.items()}
    metrics = rt.run(max_iterations=2, progress=False)
    assert metrics["plans_done"] == 2 and metrics["D_motion"] > 0 and metrics["D_task"] >= metrics["D_motion"]
    refined = metrics["plans_done"] + metrics["plans_failed"] + metrics["unstable_problems"]  # each counted under its origin
    assert sum(metrics[f"plans_from_{o}"] for o in ORIGINS) == refined and metrics["plans_from_new"] >= 1
    assert rt.motion_planner.use_policy == (feedback in ("motion", "full"))
    if feedback != "none":  # the planner got the trainer's weights for its rollouts
        assert rt.motion_planner.motion_policy is not None
    if feedback == "full":  # the untrained task policy's mistakes became negatives and new problems
        assert metrics["rollouts"] == 2 and metrics["D_neg"] > 0 and (metrics["Q_task"] > 0 or rt.task_planner.plans > 2)
    for k, t in rt.trainers.items():
        assert t.steps == 6 and any(not torch.equal(a, b) for a, b in zip(before[k], t.net.parameters()))
    assert (tmp_path / "checkpoint.pt").exists() and (tmp_path / "datasets" / "D_motion").exists()
    assert (tmp_path / "metrics.csv").read_text().count("\n") == 3  # header + 2 iterations


def test_the_inline_runtime_publishes_the_moving_average(tmp_path):
    """With ema_decay the rollout worker runs, and the checkpoint's policy holds, each trainer's average, which
    has followed every gradient step and differs from the raw weights the checkpoint keeps for a resume."""
    from tamp_ocp.workers import published_weights

    rt = near_runtime(tmp_path, "feedback=full", "train.extensions.ema_decay=0.5")
    rt.run(max_iterations=2, progress=False)
    state = load_checkpoint(rt.checkpoint())["trainers"]
    for kind, trainer in rt.trainers.items():
        assert state[kind]["n_averaged"] == trainer.steps == 6
        average = published_weights(state[kind])
        assert any(not torch.equal(average[n], w) for n, w in state[kind]["net"].items())
        rollout_net = {"task": rt._rollout_task_net, "motion": rt._rollout_motion_net}[kind]
        assert all(torch.equal(average[n], w) for n, w in rollout_net.state_dict().items())


def test_a_resumed_run_keeps_its_rollout_and_label_counts(tmp_path):
    from tamp_ocp.workers import LABEL_COUNTS

    labelled = ("feedback=full", "train.extensions.planner_labels=true")
    rt = near_runtime(tmp_path, *labelled)
    before = rt.run(max_iterations=1, progress=False)
    resumed = near_runtime(tmp_path, *labelled)
    assert resumed.metrics()["labelled_rows"] == 0
    resumed.resume(tmp_path)
    after = resumed.metrics()
    assert before["rollouts"] == 1 and before["labelled_rows"] > 0 and before["label_plans"] > 0
    kept = ("rollouts", "rollout_successes", "refused_pushes", "plans_done", *LABEL_COUNTS)
    assert all(after[k] == before[k] for k in kept)


def test_steps_after_the_post_conditions_hold_are_labelled_with_the_next_action():
    from tamp_ocp.tamp import ActionRecord
    from tamp_ocp.workers import task_rows

    domain = make_domain("pick2d", n_objects=1)
    d = domain.observation_size
    grasp = ActionRecord("moveto_and_grasp(obj0)", 0.1, 3, 4, True, "executed", np.zeros((4, d), np.float32), np.zeros((4, 4)),
                         post_held=np.array([False, False, True, True]))
    transfer = ActionRecord("transfer(obj0, targ3)", 0.1, 3, 4, True, "executed", np.zeros((4, d), np.float32), np.zeros((4, 4)))
    rows = task_rows(domain, grasp, transfer)
    assert rows["action"].tolist() == [0, 0, 1, 1] and rows["target"].tolist() == [0, 0, 3, 3]
    assert "control" not in rows.keys()
    assert task_rows(domain, transfer)["action"].tolist() == [1, 1, 1, 1]  # the last action keeps its labels


def test_a_problem_the_expert_cannot_refine_is_abandoned_after_two_failures():
    """An object pressed against the right wall cannot be grasped (a finger tip would enter the wall). The first
    failure goes back to Q_task (top priority, with its facts); the second abandons it, counted. Each failure is
    counted under its problem's origin."""
    from tamp_ocp.ocp import SqpOptions
    from tamp_ocp.workers import MotionPlanner, ProblemItem, ProblemSampler, TaskPlanner

    domain = make_domain("pick2d", n_objects=1, horizons=HORIZONS)
    wall_x = domain.layout.robot.workspace[1]
    problem = Pick2DProblem(np.array([wall_x - 2.1, -5.0, 0.0]), np.array([[wall_x - domain.layout.object_radius, -5.0]]), np.array([7]))
    expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20), solver_options=SqpOptions(max_iterations=8, max_time_s=2.0))
    q_task, q_motion = PriorityQueue("Q_task"), PriorityQueue("Q_motion")
    planner = TaskPlanner(domain, expert.planner, ProblemSampler(domain, q_task, p_new=0.0), q_motion)
    motion = MotionPlanner(domain, expert, q_motion, q_task, None, None, load_config())
    q_task.push(ProblemItem(problem), 0.0)
    assert planner.step() and not motion.step()
    assert len(q_task) == 1 and motion.stats.plans_failed == 1 and motion.stats.problems_abandoned == 0
    assert (motion.stats.plans_from_new, motion.stats.failed_from_new, motion.stats.plans_from_failure) == (1, 1, 0)
    retry = q_task.pop()
    assert retry.origin == "failure" and retry.failures == 1 and retry.priority == 1.0
    q_task.push(retry, retry.priority)
    assert planner.step() and not motion.step()
    assert len(q_task) == 0 and motion.stats.plans_failed == 2 and motion.stats.problems_abandoned == 1
    assert (motion.stats.plans_from_failure, motion.stats.failed_from_failure, motion.stats.plans_from_new) == (1, 1, 1)


def test_the_task_planner_waits_while_plans_ahead_plans_wait_in_q_motion():
    from tamp_ocp.workers import ProblemSampler, TaskPlanner

    domain = make_domain("pick2d", n_objects=1, horizons=HORIZONS)
    q_task, q_motion = PriorityQueue("Q_task"), PriorityQueue("Q_motion")
    planner = TaskPlanner(domain, FastDownwardPlanner(timeout_s=20), ProblemSampler(domain, q_task, p_new=1.0), q_motion, plans_ahead=2)
    assert planner.step() and planner.step()
    assert not planner.step() and len(q_motion) == 2 and planner.plans == 2  # two plans wait: nothing planned
    q_motion.pop()  # a motion planner takes one
    assert planner.step() and len(q_motion) == 2 and planner.plans == 3
    with pytest.raises(ValueError, match="plans_ahead=0"):
        TaskPlanner(domain, FastDownwardPlanner(), ProblemSampler(domain, q_task, p_new=0.5), q_motion, plans_ahead=0)


def test_a_problem_whose_execution_diverges_is_abandoned_counted_and_the_planner_goes_on():
    """The motion planner's simulator really diverges in the middle of executing a plan (a velocity beyond
    MuJoCo's limit, injected into the real physics at the 3rd control step): the problem is dropped and counted,
    none of its rows is kept, and the next problem is refined as usual."""
    from tamp_ocp.config import build_expert, load_config
    from tamp_ocp.runtime.inline import make_datasets
    from tamp_ocp.workers import MotionPlanner, PriorityQueue, ProblemSampler, TaskPlanner

    cfg = load_config(["domain.n_objects=1"])
    domain, expert = build_expert(cfg)
    q_task, q_motion = PriorityQueue("Q_task"), PriorityQueue("Q_motion")
    d_task, d_motion, _ = make_datasets(cfg.train, 0)
    tasks = TaskPlanner(domain, expert.planner, ProblemSampler(domain, q_task, 1.0, 0), q_motion, 4)
    while len(q_motion) < 2:
        tasks.step()
    planner = MotionPlanner(domain, expert, q_motion, q_task, d_motion, d_task, cfg, seed=0)
    step, calls = planner.sim.step, []

    def diverging_step(u):
        calls.append(1)
        if len(calls) == 3:
            planner.sim.physics.data.qvel[:] = 1e12
        step(u)

    planner.sim.step = diverging_step
    planner.step()
    assert planner.stats.unstable_problems == 1 and planner.stats.plans_done == 0 and len(d_motion) == 0 and len(calls) == 3
    planner.sim.step = step
    assert planner.step() and planner.stats.plans_done == 1 and len(d_motion) > 0 and planner.stats.unstable_problems == 1


def test_part2_offline_plans_the_labelled_states_first_in_order_then_q_task_then_new_problems(tmp_path):
    from tamp_ocp.config import build_expert, build_runtime
    from tamp_ocp.errors import ConfigError
    from tamp_ocp.schema import Part2Config
    from tamp_ocp.workers import LabelFile, ProblemItem, ProblemSampler, labelled_problems

    domain = make_domain("pick2d", n_objects=1, horizons=HORIZONS)
    sim = domain.make_sim()
    states = [domain.reset(sim, domain.sample_problem(s)) for s in (3, 4, 5)]
    labels = LabelFile(tmp_path / "labels.jsonl")  # as the labeller writes it: a mark, an earlier state, an uncertain one
    labels.append([{"domain": "pick2d", "n_objects": 1, "seed": s, "rollout": f"rollout_{s}.npz", "t": t, "marked_t": 6, "label": lab,
                    "configuration": domain.configuration(sim, st).tolist(), "goal": st.goal.tolist()}
                   for s, st, t, lab in ((3, states[0], 6, "during"), (4, states[1], 0, "after"), (5, states[2], 6, "uncertain"))])
    problems = labelled_problems(domain, Part2Config("offline", str(labels.path)))
    assert len(problems) == 2  # the uncertain line plans nothing
    for problem, state in zip(problems, states):  # each rebuilds its state exactly
        assert np.allclose(domain.configuration(sim, domain.reset(sim, problem)), domain.configuration(sim, state))
    q_task = PriorityQueue("Q_task")
    queued = ProblemItem(domain.sample_problem(9))
    q_task.push(queued, 1.0)
    sampler = ProblemSampler(domain, q_task, p_new=0.0, labelled=problems)
    order = [sampler.next() for _ in range(4)]
    assert order[0].problem is problems[0] and order[1].problem is problems[1] and order[2] is queued
    assert order[3].problem.seed is not None and len(q_task) == 0  # then P, Q_task being empty
    with pytest.raises(ConfigError, match="part2.labels"):
        labelled_problems(domain, Part2Config("offline", None))
    with pytest.raises(ConfigError, match="labels of pick2d with 2 objects"):
        labelled_problems(make_domain("pick2d", n_objects=2), Part2Config("offline", str(labels.path)))
    with pytest.raises(ConfigError, match="part2"):
        load_config(["part2=offline", "part2.name=later"])
    with pytest.raises(ConfigError, match="task or full while part2=online"):  # the labeller watches structured rollouts
        load_config(["part2=online", "feedback=none"])
    cfg = load_config(["part2=offline", f"part2.labels={labels.path}"])
    domain, expert = build_expert(cfg)
    runtime = build_runtime(cfg, domain, expert, tmp_path / "run")
    assert len(runtime.sampler.labelled) == 2


class MarkAtSix:
    """A labeller that presses → then space on every rollout: a mark at step 6, and step 0 recorded as 'after'."""

    def keys(self, configurations):
        return ["right", "space"]


def test_part2_online_classifier_labels_rollouts_while_training_plans_the_marks_first_and_resumes(tmp_path):
    """Algorithms 5 and 8 in the inline loop: each structured rollout goes to Q_roll, the labeller's marks to
    RUN/labels.jsonl (Q_label) with the states of the rollout, and from there to D_class and Q_prob; the
    classifier trains on D_class and ranks the next rollouts; the sampler serves a marked state before the
    classifier's and both before P. A resumed run rebuilds D_class from the file and keeps the classifier."""
    from tamp_ocp.workers import LabelFile

    overrides = ("feedback=full", "part2=online_classifier", "part2.labeller=scripted", "part2.classifier_min_rows=2", "part2.top_n=2",
                 "part2.classifier_steps=5")
    rt = near_runtime(tmp_path, *overrides)
    rt.part2.labelling.labeller = MarkAtSix()
    rt.run(max_iterations=1, progress=False)  # plan, one rollout, label it, train the classifier, rank the rollout
    assert rt.rollouts.episodes == 1
    episode = rt.rollouts.last_episode
    configurations = torch.cat([episode["configuration"], episode["next", "configuration"][-1:]]).numpy()
    rows = LabelFile(tmp_path / "labels.jsonl").rows
    assert [(r["t"], r["marked_t"], r["label"]) for r in rows] == [(6, 6, "during"), (0, 6, "after")]
    assert np.allclose(rows[0]["configuration"], configurations[6]) and np.allclose(rows[1]["configuration"], configurations[0])
    m = rt.metrics()
    assert m["label_lines"] == 2 and m["D_class"] == 2 and m["labelled_pushes"] == 2
    assert m["classified_pushes"] == 2  # trained on the two marks, it ranked that same rollout's states
    served = [rt.sampler.next() for _ in range(5)]
    assert [s.origin for s in served] == ["labelled", "labelled", "classified", "classified", "new"]
    sim = rt.domain.make_sim()
    assert np.allclose(rt.domain.configuration(sim, rt.domain.reset(sim, served[0].problem)), configurations[6])  # the marked state
    rt.checkpoint()
    latest = sorted((tmp_path / "rollouts" / "latest").glob("rollout_*.npz"))  # for the viewer of the run
    with np.load(latest[-1]) as z:
        assert len(latest) == 1 and np.allclose(z["configurations"], configurations)
    weights = {k: v.clone() for k, v in rt.part2.sampling.classifier.state_dict().items()}
    resumed = near_runtime(tmp_path, *overrides)
    resumed.resume(tmp_path)
    m2 = resumed.metrics()
    assert m2["label_lines"] == 2 and m2["D_class"] == 2 and m2["classified_pushes"] == 2
    assert all(torch.equal(weights[k], v) for k, v in resumed.part2.sampling.classifier.state_dict().items())
    assert resumed.part2.sampling.labels.new_rows() == []  # the lines read before the checkpoint are not read again
