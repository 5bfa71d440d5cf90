"""The planning workers of the report: ProblemSampler (P_prob + Q_task), TaskPlanner (Algorithm 2) and
MotionPlanner (Algorithm 3).

A :class:`ProblemItem` is a problem as the queues carry it: a start configuration x (a domain problem), the
discovered facts Θ, and how it was reached (``origin``). The motion planner refines a plan action by action:
with ``use_policy`` it first rolls the motion policy π_motion(·|a_i) out from the current state (the rollout
is undone), initialises the OCP with that rollout and adds the policy-deviation cost ‖τ − τ̂‖²_A; it executes
every refined action in the simulator and keeps its samples only if the post-conditions hold (D_motion); a
failure adds the discovered facts and pushes the current state back to Q_task; a plan that reaches the goal
labels D_task.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import torch
from tensordict import TensorDict

from tamp_ocp.domains.tracking import ExecutionNoise
from tamp_ocp.errors import InvalidPlan, PlanningFailed, SimulationUnstable
from tamp_ocp.ocp import costs
from tamp_ocp.tamp import TampExpert, plan_task
from tamp_ocp.workers.queues import PriorityQueue

_LOG = logging.getLogger(__name__)


@dataclass
class ProblemItem:
    problem: Any
    facts: frozenset = frozenset()
    origin: str = "new"  # one of ORIGINS
    plan: list | None = None
    priority: float = 0.0
    failures: int = 0  # failed refinements of this problem's lineage so far


ORIGINS = ("new", "failure", "rollout", "labelled", "classified")  # how a problem reached the planners (ProblemItem.origin)
ORIGIN_COUNTS = tuple(f"{kind}_from_{origin}" for kind in ("plans", "failed") for origin in ORIGINS)  # MotionStats fields, metrics.csv columns
MAX_FAILURES = 2  # failed refinements of one problem before it is abandoned (MotionPlanner)


class ProblemSampler:
    """Next problem (Algorithm 5's order): the human-labelled states first (``labelled``, in order: ``part2=offline``),
    then Q_prob's highest-priority item (``q_prob``: the states a labeller marked, then the classifier's, under
    ``part2=online`` and ``online_classifier``), then a new one from P_prob with probability ``p_new`` (or when Q_task
    is empty), else Q_task's highest-priority item."""

    def __init__(self, domain, q_task: PriorityQueue, p_new: float, seed: int = 0, labelled=(), q_prob=None):
        self.domain, self.q_task, self.p_new, self.q_prob = domain, q_task, p_new, q_prob
        self.rng = np.random.default_rng(seed)
        self.labelled = list(labelled)

    def next(self) -> ProblemItem:
        if self.labelled:
            return ProblemItem(self.labelled.pop(0), origin="labelled")
        if self.q_prob is not None and len(self.q_prob):
            return self.q_prob.pop()
        if len(self.q_task) and self.rng.random() >= self.p_new:
            return self.q_task.pop()
        return ProblemItem(self.domain.sample_problem(int(self.rng.integers(2**31))))


class TaskPlanner:
    """Algorithm 2: pop a problem, plan from the symbolic state of x and Θ, push (problem, plan) to Q_motion.

    ``plans_ahead``: while Q_motion holds that many plans, :meth:`step` waits (plans nothing, returns False). A task
    planner running beside slower motion planners would otherwise fill Q_motion faster than they empty it, and
    the plans of lower priority (new problems) would wait there for ever (None: no limit)."""

    def __init__(self, domain, planner, sampler: ProblemSampler, q_motion: PriorityQueue, plans_ahead: int | None = None):
        if plans_ahead is not None and plans_ahead < 1:
            raise ValueError(f"plans_ahead={plans_ahead}: the motion planners need at least one plan waiting (or None: no limit)")
        self.domain, self.planner, self.sampler, self.q_motion, self.plans_ahead = domain, planner, sampler, q_motion, plans_ahead
        self.sim = domain.make_sim()
        self.plans = self.failures = 0

    def step(self) -> bool:
        if self.plans_ahead is not None and len(self.q_motion) >= self.plans_ahead:
            return False
        item = self.sampler.next()
        state = self.domain.reset(self.sim, item.problem)
        try:
            item.plan = plan_task(self.domain, self.planner, self.sim, state, item.facts)
        except (PlanningFailed, InvalidPlan):
            self.failures += 1
            return False
        self.q_motion.push(item, item.priority)
        self.plans += 1
        return True


def state_as_problem(domain, sim, state):
    """The current simulator state as a new problem (x0 := x), for pushing back to Q_task."""
    return domain.problem_from_configuration(domain.configuration(sim, state), domain.goal(state))


@dataclass
class MotionStats:
    """The motion planner's cumulative counts. ``plans_from_<origin>`` / ``failed_from_<origin>`` split the plans
    refined and the refinements that failed by the problem's :data:`ORIGINS` (where the planners' failures come from)."""

    supervised_steps: int = 0
    refinement_time_s: float = 0.0
    plans_done: int = 0
    plans_failed: int = 0
    actions_refined: int = 0
    problems_abandoned: int = 0  # dropped after max_failures failed refinements (counted, never silent)
    unstable_problems: int = 0  # dropped because the simulator diverged while the plan was executed (SimulationUnstable)
    cold_fallbacks: int = 0  # actions whose OCP failed from the policy's rollout and was tried again from the cold guess
    plans_from_new: int = 0
    plans_from_failure: int = 0
    plans_from_rollout: int = 0
    plans_from_labelled: int = 0
    plans_from_classified: int = 0
    failed_from_new: int = 0
    failed_from_failure: int = 0
    failed_from_rollout: int = 0
    failed_from_labelled: int = 0
    failed_from_classified: int = 0

    def count(self, origin: str, failed: bool) -> None:
        """One refinement of a problem of ``origin`` (one of :data:`ORIGINS`), failed or not."""
        setattr(self, f"plans_from_{origin}", getattr(self, f"plans_from_{origin}") + 1)
        if failed:
            setattr(self, f"failed_from_{origin}", getattr(self, f"failed_from_{origin}") + 1)

    @property
    def time_per_supervised_step(self) -> float:
        return self.refinement_time_s / max(self.supervised_steps, 1)


class MotionPlanner:
    """Algorithm 3. ``motion_policy(obs (B, d) tensor, labels dict) -> controls (B, 4)``; None = cold start.

    A failed refinement goes back to Q_task with its new facts unless its problem has failed ``max_failures``
    (:data:`MAX_FAILURES`) times: a state the expert cannot refine (e.g. an object pushed against a wall) would otherwise come back
    at the top of Q_task forever."""

    def __init__(self, domain, expert: TampExpert, q_motion: PriorityQueue, q_task: PriorityQueue, d_motion, d_task, cfg, seed: int = 0):
        """``cfg``: the run's :class:`~tamp_ocp.schema.Config`: whether π_motion initialises the OCPs
        (``cfg.use_motion_policy``, once :attr:`motion_policy` is set), the deviation cost's weight, and the
        extension ``train.extensions.execution_noise`` (the expert's executions perturbed, :class:`ExecutionNoise`,
        drawn from ``seed``)."""
        self.domain, self.expert, self.q_motion, self.q_task = domain, expert, q_motion, q_task
        self.d_motion, self.d_task = d_motion, d_task
        self.motion_policy: Callable | None = None
        self.use_policy, self.deviation_weight = cfg.use_motion_policy, cfg.train.deviation_weight
        self.sim = domain.make_sim()
        self.stats = MotionStats()
        self.max_failures = MAX_FAILURES
        expert.initializer = self._initializer
        scale = cfg.train.extensions.execution_noise
        if scale > 0:
            expert.noise = ExecutionNoise(scale, len(domain.control_limits()), (domain.gripper_dof,), seed)

    def _initializer(self, action, state, problem, cold_init):
        if not (self.use_policy and self.motion_policy is not None):
            return cold_init
        return initialize_from_policy(self.domain, self.sim, self.motion_policy, action, problem, cold_init, self.deviation_weight)

    def step(self) -> bool:
        item = self.q_motion.pop()
        if item is None:
            return False
        state = self.domain.reset(self.sim, item.problem)
        records, trajectory = [], [state.robot.copy()]
        t0 = time.perf_counter()
        try:
            ok, state, failed_action, error = self.expert.refine_plan(self.sim, state, item.plan, records, trajectory)
        except SimulationUnstable as e:  # the state after it is MuJoCo's reset: nothing of this plan is kept
            self.stats.refinement_time_s += time.perf_counter() - t0
            self.stats.unstable_problems += 1
            self.stats.count(item.origin, failed=True)
            _LOG.warning("problem abandoned (%s): %s", item.origin, e)
            return False
        self.stats.refinement_time_s += time.perf_counter() - t0
        self.stats.actions_refined += len(records)
        self.stats.cold_fallbacks += sum(rec.cold_fallback for rec in records)
        for rec in records:
            if rec.success:
                self.d_motion.extend(motion_rows(self.domain, rec))
                self.stats.supervised_steps += len(rec.observations)
        self.stats.count(item.origin, failed=not ok)
        if not ok:
            self.stats.plans_failed += 1
            _LOG.info("refinement failed (%s problem): %s %s: %s", item.origin, failed_action, records[-1].status, records[-1].failed)
            if item.failures + 1 >= self.max_failures:
                self.stats.problems_abandoned += 1
                return False
            facts = frozenset(item.facts | self.domain.failure_facts(failed_action, state, error))
            self.q_task.push(ProblemItem(state_as_problem(self.domain, self.sim, state), facts, "failure", priority=1.0,
                                         failures=item.failures + 1), 1.0)
            return False
        self.stats.plans_done += 1
        if self.domain.success(state):
            for i, rec in enumerate(records):
                self.d_task.extend(task_rows(self.domain, rec, records[i + 1] if i + 1 < len(records) else None), "optimal")
        return True


def motion_rows(domain, rec) -> TensorDict:
    """Rows of one executed action: observation, controls and the action's labels (one per head)."""
    n = len(rec.observations)
    labels = domain.action_labels(rec.action)
    data = {"observation": torch.as_tensor(rec.observations), "control": torch.as_tensor(rec.controls, dtype=torch.float32)}
    data.update({k: torch.full((n,), v, dtype=torch.long) for k, v in labels.items()})
    return TensorDict(data, batch_size=[n])


def initialize_from_policy(domain, sim, motion_policy, action, problem, cold_init: np.ndarray, deviation_weight: float) -> np.ndarray:
    """Roll π_motion(·|action) out from the simulator's state (then undo it), add the policy-deviation cost
    ‖τ − τ̂‖²_A around that rollout to ``problem`` and return the rollout as the initial guess; a rollout that is not
    finite (the policy output NaN) is logged and ``cold_init`` returned, with no deviation cost."""
    tau = policy_rollout(domain, sim, motion_policy, str(action), problem.horizon)
    if not np.all(np.isfinite(tau)):  # a policy that outputs NaN: the cold start, without a reference to follow
        _LOG.warning("%s: the motion policy's rollout is not finite; the OCP starts cold", action)
        return cold_init
    tau = np.clip(tau, problem.robot.lower, problem.robot.upper)
    g = domain.gripper_dof
    tau[:, g] = cold_init[:, g]  # the gripper schedule is the action's own; the policy proposes the motion
    problem.add_cost("follow_policy", costs.PolicyDeviation(tau, weights=np.asarray(domain.deviation_weights)), deviation_weight)
    return tau


def task_rows(domain, rec, next_rec=None) -> TensorDict:
    """D_task rows of one executed action. Steps at which its post-conditions already held (e.g. the fingers
    closing on a grasped object) are labelled with the next action: the task policy should move on there, and
    labelling them with the finished action would teach it a fixed point (the redundant-action case of Alg. 4)."""
    rows = motion_rows(domain, rec).exclude("control")
    if next_rec is not None and rec.post_held is not None and rec.post_held.any():
        done = torch.as_tensor(rec.post_held)
        for k, v in domain.action_labels(next_rec.action).items():
            rows[k] = torch.where(done, torch.full_like(rows[k], v), rows[k])
    return rows


def policy_initializer(domain, sim, motion_policy, deviation_weight: float) -> Callable:
    """A :attr:`TampExpert.initializer` that starts every OCP from ``motion_policy``'s rollout in ``sim``'s state, with the
    deviation cost around it (:func:`initialize_from_policy`): ``run.py mode=plan checkpoint=...``."""

    def initializer(action, state, problem, cold_init):
        return initialize_from_policy(domain, sim, motion_policy, action, problem, cold_init, deviation_weight)

    return initializer


def policy_rollout(domain, sim, motion_policy, action: str, horizon: int) -> np.ndarray:
    """Configurations at the knots (horizon + 1, nq) of π_motion(·|action) run from the simulator's current state,
    ``domain.steps_per_knot`` control steps per knot: on the domain's own model where it has one
    (``domain.rollout_predictor``, e.g. robosuite's kinematic rollout), else in the simulator, restored afterwards."""
    state = domain.read_state(sim)
    predict = domain.rollout_predictor(sim, state) if hasattr(domain, "rollout_predictor") else None
    snap = sim.snapshot() if predict is None else None
    labels = {k: torch.tensor([v]) for k, v in domain.action_labels(action).items()}
    qs = [state.robot.copy()]
    lim = domain.control_limits()
    with torch.inference_mode():
        for _ in range(horizon * domain.steps_per_knot):
            obs = torch.as_tensor(domain.observe_state(state)).unsqueeze(0)
            u = np.clip(motion_policy(obs, labels)[0].numpy().astype(float), -lim, lim)
            if not np.all(np.isfinite(u)):  # never stepped: the caller sees a rollout that is not finite
                qs = [np.full_like(qs[0], np.nan)] * (horizon * domain.steps_per_knot + 1)
                break
            if predict is not None:
                state = predict(state, u)
            else:
                sim.step(u)
                state = domain.read_state(sim)
            qs.append(state.robot.copy())
    if snap is not None:
        sim.restore(snap)
    return np.array(qs[:: domain.steps_per_knot])
