"""Task labels for the states a structured rollout visited, from the task planner (DAgger-like; not in the report).

The report's structured rollouts (Algorithm 4) label D_task only with goal-reaching episodes, each step with the
action the task policy followed, and hand the planner new problems through Q_task. Under a fixed wall budget the
motion planners refine only a fraction of those problems (Q_task held ~6k after a 60-minute 2-object Ray run), so the
states the task policy itself leads into are rarely labelled, and a detour that still reached the goal is labelled as
followed. With ``train.extensions.planner_labels`` every step of every episode gets the planner's choice instead: the task planner
(Fast Downward, the expert's own) plans from the step's symbolic state, which is cheap next to refining the plan.

A step keeps the action the policy followed where the planner agrees with it: where that action, at the symbolic
state it started in, begins a plan as short as the planner's (``good``), the steps until its post-conditions hold are
labelled with it, as the planner's own rows label an action until it finishes. Equally short alternatives (which of
two objects off their targets to grasp first) are thus not relabelled, which would teach the task policy to switch
between them. An action whose execution stalls (the symbolic state unchanged for ``stall_horizons`` times its schema's
horizon, in control steps, its post-conditions still not met: e.g. an object released beside its target, the
fingers backed away) has ended without them, and the planner, which would have replanned there, labels the rest.
Every other step gets the action followed next if that one is good at the step's state, else the first action of
the planner's plan from it, with the objects in the domain's order (``domain.order_plan`` at the step's
configuration: pick2d's ``plan_order``). Plans are cached by (symbolic state, goal).

``ties='planner'`` (``train.extensions.planner_label_ties``) keeps an action followed only where it is the planner's own first
action there, in the domain's order, not merely as short: the labels become a function of the symbolic state (and,
under a geometric ``plan_order``, the configuration) instead of the history that chose between equal alternatives.
The default ``'followed'`` keeps every equally short choice, so the same state can be labelled with either object,
whichever the rollout happened to take; a task net fitted to both ranks them nearly equal there, and the policy alone
switched between them every few steps in 2-object failures (approaching obj0, obj1, obj0, ...).

The labels change D_task only: every negative of the rollout (Algorithm 4's rejections) still goes to D_neg, as in
the report, even where the step's label is the very action the negative rejects.
"""

from __future__ import annotations

from collections import OrderedDict

import torch

from tamp_ocp.errors import InvalidPlan, PlanningFailed
from tamp_ocp.schema import LABEL_TIES
from tamp_ocp.task import Literal, Problem, apply, ground_literals, missing_literals


class PlannerLabeller:
    """``domain``: the rollout's domain (its ``symbolic`` schemas, ``symbol_objects``, ``ground_action``,
    ``action_labels``, ``steps_per_knot``); ``planner``: a task planner (``plan(Problem) -> list[GroundAction]``);
    ``atoms``: the env's atom order (``DomainEnv.atoms``); ``heads``: the policy's head order (labels are tuples in
    that order); ``stall_horizons``, ``ties`` (one of LABEL_TIES): see the module docstring."""

    def __init__(self, domain, planner, atoms, heads, stall_horizons: float = 2.0, cache_size: int = 20_000,
                 ties: str = "followed"):
        if ties not in LABEL_TIES:
            raise ValueError(f"planner label ties {ties!r}: expected one of {LABEL_TIES}")
        self.domain, self.planner, self.atoms, self.heads, self.ties = domain, planner, list(atoms), list(heads), ties
        self.stall_horizons = stall_horizons
        self.objects = domain.symbol_objects()
        self.cache_size = cache_size
        self._plans: OrderedDict = OrderedDict()  # (state, goal) → (plan length, first action labels, problem, plan) or None
        self._good: OrderedDict = OrderedDict()  # (labels, state, goal) → good(); asked at every step of a segment
        self.plans = self.planning_failures = self.relabelled = self.rows = 0

    # -- the planner's view ------------------------------------------------------------------------------
    def _plan(self, state: frozenset, goal: frozenset):
        """(length, first action as labels, problem, plan) of the planner's plan from ``state``; (0, None, None, [])
        where the goal holds; None where it finds none."""
        key = (state, goal)
        if key in self._plans:
            self._plans.move_to_end(key)
            return self._plans[key]
        if goal <= state:
            value = (0, None, None, [])
        else:
            problem = Problem(self.domain.symbolic, self.objects, state, tuple(Literal(a) for a in sorted(goal)), name="planner_labels")
            self.plans += 1
            try:
                plan = self.planner.plan(problem)
                value = (len(plan), self._labels(plan[0]), problem, plan)
            except (PlanningFailed, InvalidPlan):
                self.planning_failures += 1
                value = None
        self._plans[key] = value
        if len(self._plans) > self.cache_size:
            self._plans.popitem(last=False)
        return value

    def _first_labels(self, best, configuration) -> tuple | None:
        """The first action's labels of the plan ``best`` (a :meth:`_plan` value) in the domain's order at
        ``configuration`` (None: the planner's order); None where there is no plan or the goal holds."""
        if best is None or best[1] is None:
            return None
        if configuration is None:
            return best[1]
        _, labels, problem, plan = best
        return self._labels(self.domain.order_plan(configuration, problem, plan)[0])

    def _labels(self, action) -> tuple:
        labels = self.domain.action_labels(str(action))
        return tuple(int(labels[h]) for h in self.heads)

    def _ground(self, labels: tuple):
        return self.domain.ground_action(dict(zip(self.heads, labels)))

    def _same_action(self, a: tuple, b: tuple) -> bool:
        """Whether the labels ``a`` and ``b`` ground to one action (they may differ in heads it does not use)."""
        return str(self._ground(a)) == str(self._ground(b))

    def _literals_hold(self, labels: tuple, which: str, state: frozenset) -> bool:
        sym = self.domain.symbolic
        lits = [lit for lit in ground_literals(sym, self._ground(labels), which) if not sym.predicates[lit.atom.predicate].discovered]
        return not missing_literals(lits, state)

    def _patience(self, labels: tuple) -> float:
        """Control steps an action may leave the symbolic state unchanged before it counts as stalled."""
        horizon = self.domain.symbolic.action(self._ground(labels).name).horizon
        return self.stall_horizons * horizon * getattr(self.domain, "steps_per_knot", 1)

    def good(self, labels: tuple, state: frozenset, goal: frozenset) -> bool:
        """Whether the action ``labels`` can start at ``state`` and begins a plan no longer than the planner's."""
        key = (labels, state, goal)
        if key not in self._good:
            self._good[key] = self._literals_hold(labels, "pre", state) and self._shortest_start(labels, state, goal)
            if len(self._good) > self.cache_size:
                self._good.popitem(last=False)
        return self._good[key]

    def _keeps(self, labels: tuple, state: frozenset, goal: frozenset, configuration) -> bool:
        """Whether a step at ``state`` keeps the action ``labels`` rather than take the planner's: it is ``good``
        and, with ``ties='planner'``, the planner's first action at ``configuration`` (the env's ``configuration``
        row, or None: the planner's order)."""
        if not self.good(labels, state, goal):
            return False
        if self.ties == "followed":
            return True
        first = self._first_labels(self._plan(state, goal), configuration)
        return first is not None and self._same_action(first, labels)

    def _shortest_start(self, labels: tuple, state: frozenset, goal: frozenset) -> bool:
        best = self._plan(state, goal)
        successor = apply(Problem(self.domain.symbolic, self.objects, state, ()), self._ground(labels), state)
        after = self._plan(successor, goal)
        return best is not None and after is not None and after[0] + 1 <= best[0]

    # -- an episode ----------------------------------------------------------------------------------------
    def label_episode(self, followed: list[tuple], symbolic: torch.Tensor, goal_atoms: torch.Tensor,
                      configurations: torch.Tensor | None = None) -> list[tuple]:
        """Labels (one tuple per step) for an episode that followed ``followed`` through the symbolic states
        ``symbolic`` (T, n_atoms) bool, towards the atoms ``goal_atoms`` (n_atoms,) bool (the env's keys);
        ``configurations`` (T, n_conf), the env's ``configuration`` key, orders the planner's objects (None: the
        planner's order)."""
        states = [frozenset(a for a, v in zip(self.atoms, row) if v) for row in symbolic.tolist()]
        goal = frozenset(a for a, g in zip(self.atoms, goal_atoms.tolist()) if g)
        starts = [t for t in range(len(followed)) if t == 0 or followed[t] != followed[t - 1]]
        conf = (lambda t: None) if configurations is None else (lambda t: configurations[t].numpy())
        out = []
        for start, end in zip(starts, starts[1:] + [len(followed)]):
            action, following = followed[start], followed[end] if end < len(followed) else None
            agreed, changed = self._keeps(action, states[start], goal, conf(start)), start
            for t in range(start, end):
                changed = t if states[t] != states[changed] else changed
                if agreed and not self._literals_hold(action, "post", states[t]) and t - changed <= self._patience(action):
                    out.append(action)
                elif following is not None and self._keeps(following, states[t], goal, conf(t)):
                    out.append(following)
                else:
                    best = self._first_labels(self._plan(states[t], goal), conf(t))
                    out.append(best if best is not None else followed[t])
        self.rows += len(out)
        self.relabelled += sum(not self._same_action(a, b) for a, b in zip(out, followed))
        return out


# a labeller's metrics columns → its counters: rows labelled, rows whose label differs from the action followed,
# planner calls and those that found no plan (their steps keep the action followed)
LABEL_COUNTS = {"labelled_rows": "rows", "relabelled_rows": "relabelled", "label_plans": "plans", "label_plans_failed": "planning_failures"}


def label_counts(labeller: PlannerLabeller) -> dict:
    """The LABEL_COUNTS columns of ``labeller``."""
    return {column: getattr(labeller, attr) for column, attr in LABEL_COUNTS.items()}
