"""The planner-as-expert (report §1.3.3, Algorithms 2–3 without the learned parts):

plan (Fast Downward on the symbolic state of the simulator) → for each action, build and solve its OCP from
the current simulator state → execute the trajectory in the simulator → check the post-conditions on the
simulator state → continue; on failure add the discovered facts and replan from the current state, at most
``max_replans`` times.

Supervision is what the simulator did: the (observation, control) samples of an action are kept only if its
post-conditions hold after execution. ``initializer(action, state, problem, cold_init)`` can replace the cold
initial guess (the learning loop passes a motion-policy rollout there); a solve from it that fails is tried again
from the cold guess.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from tamp_ocp.errors import InvalidPlan, OcpInfeasible, PlanningFailed
from tamp_ocp.ocp import IpoptOptions, RecordIterates, SqpOptions, solve
from tamp_ocp.schema import options_of
from tamp_ocp.task import GroundAction


def solver_options(domain, solver: str, values: dict | None = None):
    """Options of ``solver`` for ``domain``: its SQP defaults (``domain.solver_defaults``) under ``values``
    (the config's ``ocp.options``); an unknown option raises :class:`ConfigError` listing the known ones."""
    cls = SqpOptions if solver == "sqp" else IpoptOptions
    return options_of(cls, values, "ocp.options", base=getattr(domain, "solver_defaults", {}) if solver == "sqp" else {})


@dataclass
class ActionRecord:
    """One refined and executed action."""

    action: str
    solve_time_s: float
    iterations: int
    horizon: int
    success: bool
    status: str
    observations: np.ndarray | None = None
    controls: np.ndarray | None = None
    failed: list[str] = field(default_factory=list)
    start_time: float | None = None  # perf_counter when execution began
    post_held: np.ndarray | None = None  # (T,) the action's post-conditions already held at that observation
    knots: np.ndarray | None = None  # (H + 1, nq) the OCP's solution (the last iterate where it was infeasible)
    guess: np.ndarray | None = None  # (H + 1, nq) the initial guess it started from (a policy rollout τ̂ where one was used)
    scene: np.ndarray | None = None  # (N + 1, k) domain.scene_pose of every state read while it was executed
    iterates: tuple = (None, None)  # with TampExpert.record_iterates: (xs (I, H + 1, nq), (cost, violation, accepted) (I, 3))
    states: np.ndarray | None = None  # (N + 1, C) domain.configuration of every state read while it was executed
    commands: np.ndarray | None = None  # (N, c) the controls of its execution (the clean ones where execution noise is on)
    cold_fallback: bool = False  # the initializer's guess failed, and the cold guess (or a further one) was tried


@dataclass
class TampResult:
    success: bool
    status: str  # 'success', 'planning_failed', 'gave_up', 'goal_not_reached'
    plan: list[str]
    actions: list[ActionRecord]
    replans: int
    time_to_first_action_s: float | None
    total_time_s: float
    planning_time_s: float
    trajectory: np.ndarray  # executed robot configurations (N, nq)
    final_state: Any = None
    message: str = ""
    initial_scene: np.ndarray | None = None  # (k,) domain.scene_pose of the problem's first state

    def scene(self) -> tuple[np.ndarray, np.ndarray]:
        """(scene poses (N, k), executing action (N,)) beside ``trajectory``: the objects' poses at every executed
        configuration, and the index in ``actions`` of the action whose execution reached it (−1: the start)."""
        rows, which = [self.initial_scene], [-1]
        for i, a in enumerate(self.actions):
            if a.scene is not None and len(a.scene) > 1:
                rows += list(a.scene[1:])
                which += [i] * (len(a.scene) - 1)
        return np.array(rows, dtype=float), np.array(which, dtype=int)

    def episode(self) -> tuple[np.ndarray, np.ndarray]:
        """(states (N + 1, C), commands (N, c)) of the whole execution: ``domain.configuration`` of every state read,
        the first one included, and the controls between them (infeasible actions executed nothing)."""
        run = [a for a in self.actions if a.states is not None and len(a.states) > 1]
        if not run:
            return np.zeros((0, 0)), np.zeros((0, 0))
        return (np.concatenate([run[0].states[:1]] + [a.states[1:] for a in run]), np.concatenate([a.commands for a in run]))

    def samples(self):
        """(observations, controls, action labels) of the successful actions: the supervision."""
        ok = [a for a in self.actions if a.success and a.observations is not None and len(a.observations)]
        if not ok:
            return np.zeros((0, 0), np.float32), np.zeros((0, 0)), []
        return (np.concatenate([a.observations for a in ok]), np.concatenate([a.controls for a in ok]),
                [a.action for a in ok for _ in range(len(a.observations))])


def iterate_arrays(iterates) -> tuple[np.ndarray, np.ndarray]:
    """(xs (I, H + 1, nq), (cost, violation, accepted) (I, 3)) of the iterates a :class:`RecordIterates` kept."""
    if not iterates:
        return np.zeros((0, 0, 0)), np.zeros((0, 3))
    return np.array([it.xs for it in iterates]), np.array([(it.cost, it.violation, float(it.accepted)) for it in iterates])


def plan_task(domain, planner, sim, state, facts=()) -> list[GroundAction]:
    """The task planner's plan from ``state`` (of ``sim``) with the discovered ``facts``, in the domain's order of
    its objects (``domain.order_plan``). Raises PlanningFailed or InvalidPlan where there is none."""
    problem = domain.task_problem(state, facts)
    return domain.order_plan(domain.configuration(sim, state), problem, planner.plan(problem))


@dataclass
class TampExpert:
    """``domain``: a domain object (e.g. :class:`~tamp_ocp.domains.pick2d.Pick2DDomain`); ``planner``: a
    task planner with ``plan(problem)``; ``solver``: 'sqp' or 'ipopt'."""

    domain: Any
    planner: Any
    solver: str = "sqp"
    solver_options: Any = None
    max_replans: int = 5
    max_init_retries: int = 2  # further initial guesses (domain.retry_inits) before a refinement fails
    initializer: Callable | None = None
    record: bool = True
    record_iterates: bool = False  # keep every SQP/IPOPT iterate of every OCP (ActionRecord.iterates), for the viewer
    noise: Any = None  # an ExecutionNoise (tamp_ocp.domains.tracking) perturbing every execution, or None

    def solve(self, sim, problem) -> TampResult:
        t0 = time.perf_counter()
        state = self.domain.reset(sim, problem)
        facts: set = set()
        records: list[ActionRecord] = []
        plan_log: list[str] = []
        trajectory = [state.robot.copy()]
        scene0 = self.domain.scene_pose(state)
        first_action_s = None
        planning_s = 0.0
        replans = 0
        message = ""
        while True:
            try:
                tp = time.perf_counter()
                plan = plan_task(self.domain, self.planner, sim, state, facts)
                planning_s += time.perf_counter() - tp
            except (PlanningFailed, InvalidPlan) as e:
                planning_s += time.perf_counter() - tp
                return self._result(False, "planning_failed", plan_log, records, replans, first_action_s, t0, planning_s, trajectory, state, str(e), scene0)
            plan_log = [str(a) for a in plan]
            ok, state, failed_action, error = self.refine_plan(sim, state, plan, records, trajectory)
            if first_action_s is None:
                started = [r.start_time for r in records if r.start_time is not None]
                first_action_s = started[0] - t0 if started else None
            if ok:
                success = self.domain.success(state)
                return self._result(success, "success" if success else "goal_not_reached", plan_log, records, replans, first_action_s, t0, planning_s,
                                    trajectory, state, message, scene0)
            facts |= self.domain.failure_facts(failed_action, state, error)
            message = f"{failed_action}: {error if error else 'post-conditions failed: ' + ', '.join(records[-1].failed)}"
            replans += 1
            if replans > self.max_replans:
                return self._result(False, "gave_up", plan_log, records, replans - 1, first_action_s, t0, planning_s, trajectory, state,
                                    f"gave up after {self.max_replans} replans; last failure: {message}", scene0)

    def refine_plan(self, sim, state, plan, records: list, trajectory: list):
        """Refine and execute ``plan`` action by action from ``state`` (Algorithm 3's inner loop).

        Returns (all succeeded, state after the last executed action, the failed action or None, its
        OcpInfeasible or None). ``records`` and ``trajectory`` are appended to."""
        for action in plan:
            ok, state, error = self._refine_and_execute(sim, action, state, records, trajectory)
            if not ok:
                return False, state, action, error
        return True, state, None, None

    def _solve(self, action: GroundAction, state, prob, init, callbacks=(), cold=None):
        """Solve from ``init``; on failure retry from ``cold`` (the cold guess, where ``init`` is an initializer's), then
        from the domain's further guesses. Returns (solution or None, last OcpInfeasible or None, wall time of all
        attempts, attempts made). ``callbacks`` see every attempt's iterates."""
        guesses, error, spent, attempts = [init] + ([cold] if cold is not None else []), None, 0.0, 0
        while guesses:
            attempts += 1
            try:
                sol = solve(prob, init=guesses.pop(0), solver=self.solver, options=self.solver_options, callbacks=callbacks)
                return sol, None, spent + sol.time, attempts
            except OcpInfeasible as err:
                spent += err.solution.time if err.solution is not None else 0.0
                if error is None and hasattr(self.domain, "retry_inits"):
                    guesses += list(self.domain.retry_inits(action, state, prob, init, err))[: self.max_init_retries]
                error = err
        return None, error, spent, attempts

    def _refine_and_execute(self, sim, action: GroundAction, state, records, trajectory):
        prob, cold = self.domain.build_ocp(action, state)
        init = cold if self.initializer is None else self.initializer(action, state, prob, cold)
        # a policy rollout that ends where the OCP cannot get from (e.g. the wrist half a turn off the grasp's yaw) is not
        # a reason to fail the action: the cold guess is tried next
        fallback = cold if init is not cold else None
        recorder = RecordIterates() if self.record_iterates else None
        sol, error, spent, attempts = self._solve(action, state, prob, init, callbacks=[recorder] if recorder else (), cold=fallback)
        iterates = iterate_arrays(recorder.iterates) if recorder else (None, None)
        if sol is None:
            last = error.solution
            records.append(ActionRecord(str(action), spent, last.iterations if last else 0, prob.horizon, False, "infeasible",
                                        failed=list(error.violations), knots=last.xs if last else None, guess=init, iterates=iterates,
                                        cold_fallback=fallback is not None))
            return False, state, error
        start = time.perf_counter()
        scene, states = [], []

        def on_step(s):
            scene.append(self.domain.scene_pose(s))
            states.append(self.domain.configuration(sim, s))

        obs, us, qs, post_held = self.domain.execute(sim, sol.xs, record=self.record, action=action, noise=self.noise, on_step=on_step)
        trajectory.extend(qs[1:])
        new_state = sim.state()
        failed = self.domain.failed_post(action, new_state)
        rec = ActionRecord(str(action), spent, sol.iterations, prob.horizon, not failed, "executed" if not failed else "post_failed",
                           obs if not failed else None, us if not failed else None, [str(lit) for lit in failed])
        rec.start_time, rec.post_held = start, post_held
        rec.knots, rec.guess, rec.scene, rec.iterates = sol.xs, init, np.array(scene), iterates
        rec.states, rec.commands = np.array(states), np.asarray(us)
        rec.cold_fallback = fallback is not None and attempts > 1
        records.append(rec)
        return not failed, new_state, None

    def _result(self, success, status, plan, records, replans, first, t0, planning_s, trajectory, state, message, initial_scene=None):
        return TampResult(success, status, plan, records, replans, first, time.perf_counter() - t0, planning_s,
                          np.array(trajectory), state, message, initial_scene)
