"""Algorithm 4's rules on scripted cases, and one structured-rollout episode through a TorchRL Collector."""

import numpy as np
import pytest
import torch

from tamp_ocp.config import load_config
from tamp_ocp.data import Dataset
from tamp_ocp.domains import make_domain
from tamp_ocp.envs import DomainEnv
from tamp_ocp.errors import ConfigError
from tamp_ocp.policy import PolicySpec, TaskPolicyNet
from tamp_ocp.workers import PriorityQueue, StructuredRollout, structured_step
from tamp_ocp.workers.rollouts import SHOVE_LEAD_STEPS, checked_shove_tolerance, recovery_indices, relabel_redundant

GRASP, TRANSFER = (0, 0, 0), (1, 0, 3)


def rollout_cfg(**options):
    """The default run config with these rollout options: ``temperature`` and ``max_steps`` (rollouts.*), the others
    train.extensions.* (free rollouts with the planner's labels, as the schema requires)."""
    overrides = [f"{'rollouts' if k in ('temperature', 'max_steps') else 'train.extensions'}.{k}={'null' if v is None else v}"
                 for k, v in options.items()]
    return load_config(overrides + (["train.extensions.planner_labels=true"] if options.get("free_rollouts") else []))


def scripted(*proposals):
    it = iter(proposals)
    return lambda k: next(it)


def test_post_not_met_rejects_the_proposal_and_pushes_x_prev():
    d = structured_step(GRASP, scripted(TRANSFER), post_holds=lambda a: False, pre_holds=lambda a: True)
    assert d.action == GRASP and d.negatives == [TRANSFER] and d.push == ["x_prev"]


def test_pre_not_met_resamples_with_negatives_until_it_holds():
    other = (2, 0, 3)
    d = structured_step(GRASP, scripted(other, other, TRANSFER), post_holds=lambda a: True, pre_holds=lambda a: a == TRANSFER)
    assert d.action == TRANSFER and d.negatives == [other, other] and d.push == ["x"]


def test_redundant_action_is_a_negative():
    d = structured_step(GRASP, scripted(GRASP), post_holds=lambda a: True, pre_holds=lambda a: True)
    assert d.action == GRASP and d.negatives == [GRASP] and d.push == ["x"] and d.redundant
    moved_on = structured_step(GRASP, scripted(TRANSFER), post_holds=lambda a: True, pre_holds=lambda a: True)
    assert moved_on.action == TRANSFER and not moved_on.redundant


def test_redundant_steps_are_labelled_with_the_action_followed_next():
    """A rollout that kept transferring after the object was over its target (steps 2, 3 redundant) labels those
    steps place, as the planner's rows do; a redundant step with nothing after it keeps its label."""
    PLACE = (2, 0, 3)
    labels = [GRASP, TRANSFER, TRANSFER, TRANSFER, PLACE, PLACE]
    redundant = [False, False, True, True, False, True]
    assert relabel_redundant(labels, redundant) == [GRASP, TRANSFER, PLACE, PLACE, PLACE, PLACE]
    assert relabel_redundant([GRASP, GRASP], [True, True]) == [GRASP, GRASP]


def test_valid_continuation_changes_nothing():
    d = structured_step(GRASP, scripted(GRASP), post_holds=lambda a: False, pre_holds=lambda a: True)
    assert d.action == GRASP and not d.negatives and not d.push


def test_one_episode_writes_negatives_and_pushes_problems():
    domain = make_domain("pick2d", n_objects=1)
    spec = PolicySpec(**domain.policy_spec())
    torch.manual_seed(0)
    task_net = TaskPolicyNet(spec)
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task"), Dataset("D_neg", mix={"negative": 1.0})
    # a motion policy that stands still: the grasp never completes, so proposals of other actions are rejected
    still = lambda obs, labels: torch.zeros(obs.shape[0], 4)  # noqa: E731
    worker = StructuredRollout(domain, DomainEnv(domain, seed=3), task_net, still, (q_task, d_task, d_neg), rollout_cfg(temperature=2.0, max_steps=10))
    try:
        assert worker.step() is False
    finally:
        worker.shutdown()
    assert len(d_neg) > 0 and len(q_task) > 0 and len(d_task) == 0
    assert len(worker.policy.log["redundant"]) == len(worker.policy.log["labels"]) and not any(worker.policy.log["redundant"])
    item = q_task.pop()
    assert item.problem.objects.shape == (1, 2) and item.origin == "rollout"
    neg = d_neg.sample(4)
    assert neg["observation"].shape == (4, domain.observation_size)
    # every negative blames at least one head, and the action head whenever it proposed another action than the
    # grasp being followed (the policy that stands still never finishes its grasp)
    blamed = torch.stack([neg[f"{h}_culprit"] for h in spec.heads], -1)
    assert (blamed.sum(-1) >= 1).all() and (neg["action_culprit"][neg["action"] != 0] == 1).all()


def test_a_failed_episode_pushes_the_state_of_its_last_action_transition():
    """§1.3: when the rollout misses the goal, the planner is asked from the last step both policies were trusted
    (here no action ever finished, so the episode's start), not from where the motion policy drove the robot."""
    domain = make_domain("pick2d", n_objects=1)
    spec = PolicySpec(**domain.policy_spec())
    torch.manual_seed(0)
    problem = domain.sample_problem(5)
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task"), Dataset("D_neg", mix={"negative": 1.0})
    drive = lambda obs, labels: torch.tensor([[0.0, 2.0, 0.0, -1.0]]).expand(obs.shape[0], 4)  # noqa: E731  (2 m/s up, open)
    env = DomainEnv(domain, problems=[problem])
    worker = StructuredRollout(domain, env, TaskPolicyNet(spec), drive, (q_task, d_task, d_neg), rollout_cfg(temperature=0.5, max_steps=10))
    try:
        assert worker.step() is False
    finally:
        worker.shutdown()
    final = worker.last_episode["next", "configuration"][-1].numpy()
    assert final[1] - problem.robot_q[1] > 1.0  # the robot did drive away
    items = [q_task.pop() for _ in range(len(q_task))]
    assert items and all(np.allclose(it.problem.robot_q[:3], problem.robot_q[:3], atol=1e-3) for it in items)


def one_failed_episode(domain, problem, motion, max_steps: int = 20, **rollout_options):
    """One structured-rollout episode of ``max_steps`` that misses the goal, from ``problem`` with the scripted
    ``motion`` policy and an untrained task net: the worker, the configurations the collector recorded and Q_task's
    items in the order it serves them."""
    torch.manual_seed(0)
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task"), Dataset("D_neg", mix={"negative": 1.0})
    worker = StructuredRollout(domain, DomainEnv(domain, problems=[problem]), TaskPolicyNet(PolicySpec(**domain.policy_spec())), motion,
                               (q_task, d_task, d_neg), rollout_cfg(temperature=0.5, max_steps=max_steps, **rollout_options))
    try:
        assert worker.step() is False
    finally:
        worker.shutdown()
    return worker, worker.last_episode["configuration"].numpy(), [q_task.pop() for _ in range(len(q_task))]


def test_a_shove_pushes_the_state_lead_steps_before_it_once_per_action():
    """The robot drives up into the object with its fingers open (facing along x, so a finger's side meets it): the
    object's travel, summed from the episode the collector recorded, first exceeds the tolerance at step t; the state
    pushed is the one SHOVE_LEAD_STEPS before t, pushed once though the shove goes on, and before the x_prev pushes
    (the episode's start). Without the tolerance only x_prev is pushed."""
    domain = make_domain("pick2d", n_objects=1)
    opening = domain.layout.robot.gripper_open
    problem = domain.problem_from_configuration(np.array([0.0, -6.0, 0.0, opening, 0.0, -4.5]), np.array([3]))
    drive = lambda obs, labels: torch.tensor([[0.0, 2.0, 0.0, -1.0]]).expand(obs.shape[0], 4)  # noqa: E731  (2 m/s up, open)
    tolerance = 0.2
    for shove_tolerance in (tolerance, None):
        worker, confs, items = one_failed_episode(domain, problem, drive, shove_tolerance=shove_tolerance)
        assert len(set(worker.policy.log["labels"])) == 1  # one action all episode (its post never holds)
        if shove_tolerance is None:
            assert worker.shoves == 0 and items and all(np.allclose(it.problem.objects, problem.objects) for it in items)
            continue
        travel = np.cumsum([domain.pushed_distance(confs[t - 1:t + 1]) for t in range(1, len(confs))])
        assert travel[-1] > 3 * tolerance  # the shove goes on well past the tolerance...
        crossed = int(np.argmax(travel > tolerance)) + 1  # the first step whose configuration shows it
        lead = confs[max(crossed - SHOVE_LEAD_STEPS, 0)]
        assert worker.shoves == 1  # ...and is pushed once, served first, then x_prev (rejected proposals' and the failure's)
        assert items[0].priority > max(it.priority for it in items[1:])
        assert np.allclose(items[0].problem.robot_q, lead[:4], atol=1e-5) and np.allclose(items[0].problem.objects.ravel(), lead[4:], atol=1e-5)
        assert len(items) > 1 and all(np.allclose(it.problem.objects, problem.objects) for it in items[1:])
        assert lead[5] < problem.objects[0, 1] + 0.05  # the object had barely moved in the state pushed
    with pytest.raises(ConfigError, match="train.extensions.shove_tolerance"):
        load_config(["train.extensions.shove_tolerance=0.0"])
    with pytest.raises(ConfigError, match="pushed_distance"):
        checked_shove_tolerance(object(), 0.2)


def test_a_shove_with_closed_fingers_is_not_a_shove():
    """The robot drives up into the object with its fingers closed: the shove check counts the objects' travel with
    the fingers open only (the domain's pushed_distance), so it sees no shove and pushes nothing at the shoves'
    priority."""
    domain = make_domain("pick2d", n_objects=1)
    closed = domain.layout.robot.gripper_closed
    problem = domain.problem_from_configuration(np.array([0.0, -6.0, 0.0, closed, 0.0, -4.5]), np.array([3]))
    drive = lambda obs, labels: torch.tensor([[0.0, 2.0, 0.0, 1.0]]).expand(obs.shape[0], 4)  # noqa: E731  (2 m/s up, closed)
    worker, confs, items = one_failed_episode(domain, problem, drive, shove_tolerance=0.2)
    assert confs[-1, 5] - problem.objects[0, 1] > 0.5 and domain.pushed_distance(confs) == 0.0  # shoved, fingers closed
    assert worker.shoves == 0 and items and all(it.priority <= 0.5 for it in items)


def test_recovery_pushes_add_states_from_inside_the_failed_action():
    """recovery_pushes=1: besides x_prev (the start, as above), the state halfway through the failed action, read
    back from the episode the collector recorded."""
    assert recovery_indices(0, 10, 1) == [4] and recovery_indices(3, 12, 2) == [6, 8] and recovery_indices(5, 7, 3) == []
    domain = make_domain("pick2d", n_objects=1)
    spec = PolicySpec(**domain.policy_spec())
    torch.manual_seed(0)
    problem = domain.sample_problem(5)
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task"), Dataset("D_neg", mix={"negative": 1.0})
    drive = lambda obs, labels: torch.tensor([[0.0, 2.0, 0.0, -1.0]]).expand(obs.shape[0], 4)  # noqa: E731
    worker = StructuredRollout(domain, DomainEnv(domain, problems=[problem]), TaskPolicyNet(spec), drive, (q_task, d_task, d_neg),
                               rollout_cfg(temperature=0.5, max_steps=10, recovery_pushes=1))
    try:
        assert worker.step() is False
    finally:
        worker.shutdown()
    items = [q_task.pop() for _ in range(len(q_task))]
    moved = [it for it in items if not np.allclose(it.problem.robot_q[:3], problem.robot_q[:3], atol=1e-3)]
    assert len(moved) == 1 and len(items) >= 2
    assert np.allclose(moved[0].problem.robot_q, worker.last_episode["configuration"][4][:4].numpy(), atol=1e-5)
    assert moved[0].problem.robot_q[1] - problem.robot_q[1] > 0.3  # it did come from the drive, not the start


def test_grasping_an_object_on_its_own_target_again_is_a_valid_switch():
    """obj0 lies on its goal target, the fingers are clear of it (place_and_retreat(obj0) finished): the schemas
    allow grasping it again, so Alg. 4 follows that proposal with no negative (the planner never plans it)."""
    from tamp_ocp.domains.pick2d import TARGETS, Pick2DProblem
    from tamp_ocp.task import Atom
    from tamp_ocp.workers.rollouts import StructuredPolicy

    domain = make_domain("pick2d", n_objects=2)
    goal = np.array([3, 6])
    env = DomainEnv(domain, problems=[Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([TARGETS[3], [4.0, -6.0]]), goal)])
    td = env.reset()
    assert {a for a, g in zip(env.atoms, td["goal_atoms"].tolist()) if g} == {Atom("at", ("obj0", "targ3")), Atom("at", ("obj1", "targ6"))}
    grasp0, grasp1, place0 = (0, 0, 0), (0, 1, 0), (2, 0, 3)
    still = lambda obs, labels: torch.zeros(obs.shape[0], 4)  # noqa: E731
    net = TaskPolicyNet(PolicySpec(**domain.policy_spec()))
    policy = StructuredPolicy(domain, env.atoms, net, still, load_config())
    proposals = iter([grasp0, grasp1])
    policy._propose = lambda obs, k: next(proposals)  # scripted proposals: first grasp obj0, then obj1
    policy.current, policy.x_prev = place0, td["configuration"].clone()
    policy(td.clone().set("step", torch.tensor(1)))
    assert policy.current == grasp0 and policy.log["negatives"] == []


def test_planner_labels_relabel_a_detour_and_keep_an_equally_short_choice():
    """Fast Downward labels the visited states (train.planner_labels). obj0 lies on its goal targ3, obj1 is off
    targ6, the fingers are clear: the episode grasps obj0 (a detour: 5 actions to the goal after it, against the
    planner's 3 from here), then obj1 (as short as the planner's plan). The detour's steps get grasp(obj1), the rest
    keep what was followed. With both objects off their targets either grasp begins a shortest plan: kept."""
    from tamp_ocp.domains.pick2d import TARGETS, Pick2DProblem
    from tamp_ocp.task import make_planner
    from tamp_ocp.workers import PlannerLabeller

    domain = make_domain("pick2d", n_objects=2)
    planner = make_planner("fast_downward")  # lama-first, plans shortened, as conf/planner
    grasp0, grasp1 = (0, 0, 0), (0, 1, 0)
    goal = np.array([3, 6])
    placed = Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([TARGETS[3], [4.0, -6.0]]), goal)
    env = DomainEnv(domain, problems=[placed])
    td = env.reset()
    labeller = PlannerLabeller(domain, planner, env.atoms, PolicySpec(**domain.policy_spec()).heads)
    state = frozenset(a for a, v in zip(env.atoms, td["symbolic"].tolist()) if v)
    goal_atoms = frozenset(a for a, g in zip(env.atoms, td["goal_atoms"].tolist()) if g)
    assert labeller._plan(state, goal_atoms)[0] == 3  # grasp, transfer and place obj1
    followed = [grasp0] * 3 + [grasp1] * 2
    labels = labeller.label_episode(followed, td["symbolic"].expand(5, -1), td["goal_atoms"])
    assert labels == [grasp1] * 5 and labeller.relabelled == 3 and labeller.rows == 5

    both_off = Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([[-4.0, -6.0], [4.0, -6.0]]), goal)
    td = DomainEnv(domain, problems=[both_off]).reset()
    for first in (grasp0, grasp1):
        assert labeller.label_episode([first] * 4, td["symbolic"].expand(4, -1), td["goal_atoms"]) == [first] * 4


def test_planner_label_ties_planner_relabel_an_equally_short_choice_to_the_planners_own():
    """Both objects off their targets: either grasp begins a shortest plan. With ties='planner' an episode that
    grasps either is labelled with the first action of the TAMP expert's task plan (plan_task, the planner's own
    order), so the two episodes' labels agree; a bad ties value is refused by name."""
    from tamp_ocp.domains.pick2d import Pick2DProblem
    from tamp_ocp.tamp import plan_task
    from tamp_ocp.task import make_planner
    from tamp_ocp.workers import PlannerLabeller

    domain = make_domain("pick2d", n_objects=2)
    planner = make_planner("fast_downward")
    both_off = Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([[-4.0, -6.0], [4.0, -6.0]]), np.array([3, 6]))
    sim = domain.make_sim()
    expert_first = str(plan_task(domain, planner, sim, domain.reset(sim, both_off))[0])
    env = DomainEnv(domain, problems=[both_off])
    td = env.reset()
    heads = PolicySpec(**domain.policy_spec()).heads
    labeller = PlannerLabeller(domain, planner, env.atoms, heads, ties="planner")
    grasps = [(0, 0, 0), (0, 1, 0)]
    labels = [labeller.label_episode([first] * 4, td["symbolic"].expand(4, -1), td["goal_atoms"]) for first in grasps]
    assert labels[0] == labels[1] and len(set(labels[0])) == 1
    assert str(domain.ground_action(dict(zip(heads, labels[0][0])))) == expert_first
    assert labeller.relabelled == 4 and labeller.rows == 8  # one episode kept, the other relabelled
    with pytest.raises(ValueError, match="followed"):
        PlannerLabeller(domain, planner, env.atoms, heads, ties="shortest")


def _two_objects_off_their_targets():
    """(domain, planner, spec, problem): 2-object pick2d, Fast Downward, and a problem with both objects off their
    targets where the TAMP expert's first action (plan_task) is grasp(obj0)."""
    from tamp_ocp.domains.pick2d import Pick2DProblem
    from tamp_ocp.tamp import plan_task
    from tamp_ocp.task import make_planner

    domain = make_domain("pick2d", n_objects=2)
    planner = make_planner("fast_downward")
    both_off = Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([[-4.0, -6.0], [4.0, -6.0]]), np.array([3, 6]))
    sim = domain.make_sim()
    assert str(plan_task(domain, planner, sim, domain.reset(sim, both_off))[0]) == "moveto_and_grasp(obj0)"
    return domain, planner, PolicySpec(**domain.policy_spec()), both_off


def test_planner_labels_keep_the_negatives_that_reject_the_planners_own_choice():
    """Both objects off their targets, a motion policy that stands still: the episode follows grasp(obj1) from its
    first step, then proposes grasp(obj0), the TAMP expert's first action (plan_task), every step; Alg. 4 rejects
    each proposal (obj1 not grasped) as a negative, where the labels (ties='planner') say obj0: all 9 still go to
    D_neg, as without planner labels."""
    from tamp_ocp.workers import PlannerLabeller

    domain, planner, spec, both_off = _two_objects_off_their_targets()
    grasp0, grasp1 = (0, 0, 0), (0, 1, 0)
    still = lambda obs, labels: torch.zeros(obs.shape[0], 4)  # noqa: E731
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task", mix={"rollout": 1.0}), Dataset("D_neg", mix={"negative": 1.0})
    env = DomainEnv(domain, problems=[both_off])
    labeller = PlannerLabeller(domain, planner, env.atoms, spec.heads, ties="planner")
    worker = StructuredRollout(domain, env, TaskPolicyNet(spec), still, (q_task, d_task, d_neg), rollout_cfg(max_steps=10), labeller=labeller)
    proposals = iter([grasp1])  # then grasp0 for ever
    worker.policy._propose = lambda obs, k: next(proposals, grasp0)
    try:
        worker.step()
    finally:
        worker.shutdown()
    assert worker.policy.log["labels"][:10] == [grasp1] * 10
    assert [n[1] for n in worker.policy.log["negatives"]] == [grasp0] * 9
    assert d_task.sample(32)["object"].eq(0).all()  # every step labelled grasp(obj0)
    assert len(d_neg) == 9 and d_neg.sample(16)["object"].eq(0).all()


def test_with_planner_labels_a_failed_episode_labels_d_task_with_the_planners_choices():
    """1 object, a motion policy that stands still, a task policy that only ever proposes transfer(obj0, targ3)
    (followed from the first step, where nothing is checked): the episode misses the goal, yet every step goes to
    D_task, labelled grasp(obj0), the planner's only first action from a state with the hand empty."""
    from tamp_ocp.task import make_planner
    from tamp_ocp.workers import PlannerLabeller

    domain = make_domain("pick2d", n_objects=1)
    spec = PolicySpec(**domain.policy_spec())
    torch.manual_seed(0)
    q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task", mix={"rollout": 1.0}), Dataset("D_neg", mix={"negative": 1.0})
    still = lambda obs, labels: torch.zeros(obs.shape[0], 4)  # noqa: E731
    env = DomainEnv(domain, seed=3)
    labeller = PlannerLabeller(domain, make_planner("fast_downward"), env.atoms, spec.heads)
    worker = StructuredRollout(domain, env, TaskPolicyNet(spec), still, (q_task, d_task, d_neg), rollout_cfg(temperature=2.0, max_steps=10), labeller=labeller)
    worker.policy._propose = lambda obs, k: TRANSFER
    try:
        assert worker.step() is False
    finally:
        worker.shutdown()
    assert worker.policy.log["labels"][:10] == [TRANSFER] * 10
    assert len(d_task) == 10 and labeller.rows == 10 and labeller.relabelled == 10
    rows = d_task.sample(32)
    assert (rows["action"] == 0).all() and (rows["object"] == 0).all()


def test_planner_labels_end_a_stalled_place():
    """place_and_retreat(obj0, targ3) starts held over targ3 (agreed: the planner's plan begins with it), then the
    object lies released beside the target with the fingers clear: the post-conditions never hold. The place keeps
    its label while the state last changed at most 2 × 7 steps ago (stall_horizons × the schema's horizon), after
    which the planner's choice from there, a grasp (of either object: both are off their targets), labels the rest."""
    from tamp_ocp.domains.pick2d import TARGETS, Pick2DProblem
    from tamp_ocp.task import Atom, make_planner
    from tamp_ocp.workers import PlannerLabeller

    domain = make_domain("pick2d", n_objects=2)
    env = DomainEnv(domain, problems=[Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([TARGETS[3], [4.0, -6.0]]), np.array([3, 6]))])
    td = env.reset()
    index = {a: i for i, a in enumerate(env.atoms)}

    def with_atoms(**truth):
        row = td["symbolic"].clone()
        for name, value in truth.items():
            predicate, *args = name.split("__")
            row[index[Atom(predicate, tuple(args))]] = value
        return row

    held_over = with_atoms(holding__obj0=True, over__obj0__targ3=True, handempty=False, at__obj0__targ3=False, retreated__obj0=False,
                           covers__obj0__targ3=False, occupied__targ3=False)
    beside = with_atoms(at__obj0__targ3=False)  # hand empty, fingers clear, obj0 covering targ3 but not on it
    place0 = (2, 0, 3)
    labeller = PlannerLabeller(domain, make_planner("fast_downward"), env.atoms, PolicySpec(**domain.policy_spec()).heads)
    labels = labeller.label_episode([place0] * 22, torch.stack([held_over] * 2 + [beside] * 20), td["goal_atoms"])
    assert labels[:17] == [place0] * 17
    assert all(a[0] == 0 for a in labels[17:])  # moveto_and_grasp


class _AlternatingTaskNet(torch.nn.Module):
    """A scripted task net: grasp, target 0, and the object alternating 1, 0, 1, … from one call to the next."""

    def __init__(self, spec):
        super().__init__()
        self.shapes, self.calls = TaskPolicyNet(spec), 0

    def forward(self, obs):
        raw = [torch.zeros_like(lg) for lg in self.shapes(obs)]
        raw[0][..., 0] = 10.0  # action: moveto_and_grasp
        raw[1][..., (self.calls + 1) % 2] = 10.0  # object
        self.calls += 1
        return tuple(raw)


def test_a_free_rollout_runs_the_argmax_without_alg4s_rules_and_writes_planner_labels_only():
    """Both objects off their targets, a motion policy that stands still, a task net that switches objects at every
    call. Structured (free_rollouts=0), Alg. 4 holds the first grasp and rejects the switches as negatives; free
    (free_rollouts=1), the episode switches at every step as evaluation would, writes no negative and pushes nothing,
    and all 10 steps go to D_task labelled grasp(obj0), the TAMP expert's first action (plan_task). Free episodes are
    counted apart; without planner labels the option is refused by name."""
    from tamp_ocp.workers import PlannerLabeller

    domain, planner, spec, both_off = _two_objects_off_their_targets()
    still = lambda obs, labels: torch.zeros(obs.shape[0], 4)  # noqa: E731
    seen = {}
    for free in (0.0, 1.0):
        q_task, d_task, d_neg = PriorityQueue("Q_task"), Dataset("D_task", mix={"rollout": 1.0}), Dataset("D_neg", mix={"negative": 1.0})
        env = DomainEnv(domain, problems=[both_off])
        labeller = PlannerLabeller(domain, planner, env.atoms, spec.heads, ties="planner")
        worker = StructuredRollout(domain, env, _AlternatingTaskNet(spec), still, (q_task, d_task, d_neg), rollout_cfg(max_steps=10,
                                                                                                                       free_rollouts=free), labeller=labeller)
        try:
            assert worker.step() is False
        finally:
            worker.shutdown()
        objects = [label[1] for label in worker.policy.log["labels"][:10]]
        seen[free] = (objects, len(d_neg), len(q_task), worker.counts())
        assert len(d_task) == 10 and d_task.sample(32)["object"].eq(0).all()  # labelled by the planner either way
    held, negatives, pushes, counts = seen[0.0]
    assert len(set(held)) == 1 and negatives > 0 and pushes > 0 and counts["rollouts"] == 1 and "free_rollouts" not in counts
    switching, negatives, pushes, counts = seen[1.0]
    assert all(a != b for a, b in zip(switching, switching[1:])) and negatives == 0 and pushes == 0
    assert counts["rollouts"] == 0 and counts["free_rollouts"] == 1 and counts["free_rollout_successes"] == 0
    with pytest.raises(ValueError, match="give a labeller"):
        StructuredRollout(domain, DomainEnv(domain, problems=[both_off]), TaskPolicyNet(spec), still, (q_task, d_task, d_neg),
                          rollout_cfg(max_steps=10, free_rollouts=0.5))
    with pytest.raises(ConfigError, match="train.extensions.free_rollouts"):
        load_config(["train.extensions.free_rollouts=0.5"])  # the schema: free episodes need the planner's labels
