"""Task-planner backends. :class:`FastDownwardPlanner` runs Fast Downward (the static build shipped by
``up-fast-downward``) through unified-planning on the PDDL export of a problem, with a time-out.

Every plan is validated (:func:`~tamp_ocp.task.symbolic.validate`) before it is returned, and by default shortened
by action elimination: lama-first's 2-object pick2d plans often detour (``transfer(obj0, targ2)`` then
``transfer(obj0, targ1)``: 29 % of the transfer rows of a 50-minute D_task), which the task policy then imitates.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections import OrderedDict
from dataclasses import dataclass

from tamp_ocp.errors import ConfigError, PlanningFailed
from tamp_ocp.schema import options_of
from tamp_ocp.task.pddl import to_pddl
from tamp_ocp.task.symbolic import GroundAction, Plan, Problem, eliminate_redundant_actions, validate

SEARCHES = {
    "lama-first": None,  # up-fast-downward's default satisficing configuration
    "astar-hmax": "astar(hmax())",  # optimal, with conditional effects (pick2d's grasp); timed out (30 s) on 5 objects
    "astar-lmcut": "astar(lmcut())",  # optimal; no conditional effects
}


@contextlib.contextmanager
def _working_directory(path: str):
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


@dataclass
class FastDownwardPlanner:
    """``search``: one of SEARCHES; ``timeout_s``: wall-clock limit of one call; ``shorten``: drop redundant
    actions from the plan (:func:`~tamp_ocp.task.symbolic.eliminate_redundant_actions`); ``cache_size``: plans
    kept by their PDDL text (0: none).

    Symbolic states repeat (pick2d's are a few facts per object over 8 targets), and Fast Downward gives the
    same plan for the same input, so a repeated problem is answered from the cache; each call otherwise costs
    about a second of CPU (reading the PDDL into unified-planning, then Fast Downward's Python translator),
    which the learning loop's planners and rollouts share the machine's cores with. Failures are not cached (a
    time-out may not repeat)."""

    search: str = "lama-first"
    timeout_s: float = 30.0
    shorten: bool = True
    cache_size: int = 4096

    def __post_init__(self):
        if self.search not in SEARCHES:
            raise ConfigError("planner.options.search", self.search, SEARCHES)
        if self.cache_size < 0:
            raise ConfigError("planner.options.cache_size", self.cache_size, "a number of plans >= 0 (0: no cache)")
        self.last_time_s = 0.0
        self.calls = self.cache_hits = 0
        self._cache: OrderedDict[tuple[str, str], Plan] = OrderedDict()

    def plan(self, problem: Problem) -> Plan:
        """A validated plan, or :class:`~tamp_ocp.errors.PlanningFailed` with the planner's status."""
        import unified_planning as up
        from unified_planning.engines import PlanGenerationResultStatus as S
        from unified_planning.io import PDDLReader
        from unified_planning.shortcuts import OneshotPlanner

        up.shortcuts.get_environment().credits_stream = None
        t0 = time.perf_counter()
        domain_text, problem_text = to_pddl(problem)
        self.calls += 1
        key = (domain_text, problem_text.split("\n", 1)[1])  # without the problem's name (its first line)
        if key in self._cache:
            self.cache_hits += 1
            self._cache.move_to_end(key)
            self.last_time_s = time.perf_counter() - t0
            return list(self._cache[key])
        up_problem = PDDLReader().parse_problem_string(domain_text, problem_text)
        params = {} if SEARCHES[self.search] is None else {"fast_downward_search_config": SEARCHES[self.search]}
        # Fast Downward's translator writes output.sas into the working directory: give every call its own,
        # or concurrent planners (tests, workers) read each other's tasks.
        with tempfile.TemporaryDirectory(prefix="tamp_ocp_fd_") as scratch, _working_directory(scratch):
            with OneshotPlanner(name="fast-downward", params=params) as planner:
                result = planner.solve(up_problem, timeout=self.timeout_s)
        self.last_time_s = time.perf_counter() - t0
        if result.status not in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY):
            status = {S.UNSOLVABLE_PROVEN: "unsolvable", S.UNSOLVABLE_INCOMPLETELY: "unsolvable", S.TIMEOUT: "timeout"}.get(result.status,
                                                                                                                            result.status.name.lower())
            hint = (f"planner.search={self.search} does not support this domain (e.g. its conditional effects): use lama-first or "
                    "astar-hmax" if status == "unsupported_problem" else None)
            raise PlanningFailed(f"Fast Downward found no plan for {problem.name}: {status}", status=status, pddl=(domain_text, problem_text),
                                 hint=hint)
        plan = [GroundAction(a.action.name, tuple(str(p) for p in a.actual_parameters)) for a in result.plan.actions]
        validate(problem, plan)
        plan = eliminate_redundant_actions(problem, plan) if self.shorten else plan
        if self.cache_size:
            self._cache[key] = list(plan)
            if len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        return plan


PLANNERS = {"fast_downward": FastDownwardPlanner}


def make_planner(name: str = "fast_downward", **options):
    """The planner ``name`` of :data:`PLANNERS` with ``options`` (its fields; an unknown one is a ConfigError)."""
    if name not in PLANNERS:
        raise ConfigError("planner.name", name, PLANNERS)
    return options_of(PLANNERS[name], options, "planner.options")
