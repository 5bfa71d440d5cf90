"""The symbolic layer of the TAMP tuple ⟨X, F, G, U, A, f, x0⟩ (report §1.2.1).

A :class:`Predicate` is defined once and serves three uses: a literal for the task planner, an OCP constraint
(through ``constraint``, a builder the domain supplies; the knot window is given where it is used), and a test
on continuous states (``holds(state, *args) -> bool``). Predicates with ``discovered=True`` are geometric facts
that only refinement failures reveal (e.g. ``obstructs``); their truth comes from the fact set Θ.

An :class:`ActionSchema` has typed ``params``, ``pre`` (literals that must hold), ``mid`` (literals that hold
throughout the motion; enforced by the OCP), ``post`` (literals that hold afterwards: the planner's effects and
the post-conditions checked on the simulator), universal conditional effects, and a default ``horizon`` in knots.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Any, Callable, Iterable, Mapping

from tamp_ocp.errors import ConfigError, InvalidPlan


@dataclass(frozen=True, order=True)
class Atom:
    """``predicate(args)``; args are object names, or ``?variables`` in schemas."""

    predicate: str
    args: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"({self.predicate}{''.join(' ' + a for a in self.args)})"

    def substitute(self, binding: Mapping[str, str]) -> "Atom":
        return Atom(self.predicate, tuple(binding.get(a, a) for a in self.args))


@dataclass(frozen=True)
class Literal:
    atom: Atom
    positive: bool = True

    def __str__(self) -> str:
        return str(self.atom) if self.positive else f"(not {self.atom})"

    def substitute(self, binding: Mapping[str, str]) -> "Literal":
        return Literal(self.atom.substitute(binding), self.positive)


def lit(predicate: str, *args: str, positive: bool = True) -> Literal:
    return Literal(Atom(predicate, tuple(args)), positive)


def neg(predicate: str, *args: str) -> Literal:
    return lit(predicate, *args, positive=False)


@dataclass
class Predicate:
    """A fluent F: X → {0, 1}. ``params`` are (variable, type) pairs."""

    name: str
    params: tuple[tuple[str, str], ...] = ()
    holds: Callable[..., bool] | None = None
    constraint: Callable[..., Any] | None = None
    discovered: bool = False
    doc: str = ""


@dataclass
class ForallWhen:
    """Universal conditional effect: for every ``var`` of ``type`` with ``condition`` true, apply ``effects``."""

    var: str
    type: str
    condition: Atom
    effects: tuple[Literal, ...]


@dataclass
class ActionSchema:
    name: str
    params: tuple[tuple[str, str], ...]
    pre: tuple[Literal, ...] = ()
    mid: tuple[Literal, ...] = ()
    post: tuple[Literal, ...] = ()
    conditional: tuple[ForallWhen, ...] = ()
    horizon: int = 20
    doc: str = ""


@dataclass
class SymbolicDomain:
    name: str
    types: tuple[str, ...]
    predicates: dict[str, Predicate]
    actions: dict[str, ActionSchema]

    def action(self, name: str) -> ActionSchema:
        if name not in self.actions:
            raise ConfigError("action", name, list(self.actions))
        return self.actions[name]


@dataclass(frozen=True)
class GroundAction:
    """An action schema bound to objects, e.g. ``transfer(obj0, targ3)``."""

    name: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.name}({', '.join(self.args)})"


@dataclass
class Problem:
    """Objects (name → type), an initial symbolic state (the true atoms) and a goal (literals)."""

    domain: SymbolicDomain
    objects: dict[str, str]
    init: frozenset[Atom]
    goal: tuple[Literal, ...]
    name: str = "problem"

    def objects_of(self, type_: str) -> list[str]:
        return [o for o, t in self.objects.items() if t == type_]


Plan = list[GroundAction]


def binding_of(domain: SymbolicDomain, action: GroundAction) -> dict[str, str]:
    schema = domain.action(action.name)
    if len(schema.params) != len(action.args):
        raise ConfigError(f"arguments of {action.name}", action.args, f"{len(schema.params)} values for {schema.params}")
    return {v: a for (v, _), a in zip(schema.params, action.args)}


def ground_literals(domain: SymbolicDomain, action: GroundAction, which: str) -> list[Literal]:
    """The ground ``pre``, ``mid`` or ``post`` literals of ``action``."""
    b = binding_of(domain, action)
    return [lit.substitute(b) for lit in getattr(domain.action(action.name), which)]


def ground_actions(problem: Problem) -> list[GroundAction]:
    """Every type-consistent binding of every schema."""
    out = []
    for schema in problem.domain.actions.values():
        choices = [problem.objects_of(t) for _, t in schema.params]
        out += [GroundAction(schema.name, tuple(args)) for args in product(*choices)]
    return out


def missing_literals(literals: Iterable[Literal], state: frozenset[Atom]) -> list[Literal]:
    return [lit for lit in literals if (lit.atom in state) != lit.positive]


def apply(problem: Problem, action: GroundAction, state: frozenset[Atom]) -> frozenset[Atom]:
    """Successor state: conditional effects are evaluated on ``state``; deletes first, then adds (PDDL)."""
    domain = problem.domain
    b = binding_of(domain, action)
    effects = ground_literals(domain, action, "post")
    for cw in domain.action(action.name).conditional:
        for obj in problem.objects_of(cw.type):
            bb = {**b, cw.var: obj}
            if cw.condition.substitute(bb) in state:
                effects += [e.substitute(bb) for e in cw.effects]
    dels = {e.atom for e in effects if not e.positive}
    adds = {e.atom for e in effects if e.positive}
    return frozenset((state - dels) | adds)


def validate(problem: Problem, plan: Plan) -> list[frozenset[Atom]]:
    """Check each action's preconditions on the symbolic states and the goal at the end.

    Returns the symbolic states s_0..s_n; raises :class:`~tamp_ocp.errors.InvalidPlan` naming the step and
    the literals that do not hold.
    """
    states = [problem.init]
    for i, action in enumerate(plan):
        missing = missing_literals(ground_literals(problem.domain, action, "pre"), states[-1])
        if missing:
            raise InvalidPlan(f"step {i} {action}: preconditions do not hold: {', '.join(map(str, missing))}", step=i, missing=map(str, missing))
        states.append(apply(problem, action, states[-1]))
    missing = missing_literals(problem.goal, states[-1])
    if missing:
        raise InvalidPlan(f"the goal does not hold after the plan: {', '.join(map(str, missing))}", step=len(plan), missing=map(str, missing))
    return states


def eliminate_redundant_actions(problem: Problem, plan: Plan) -> Plan:
    """Greedy action elimination (Fink & Yang 1992): drop any action without which the plan stays valid, until
    none can be dropped. A satisficing search can detour (``transfer(o, t')`` then ``transfer(o, t)``); the
    policies imitate the plans, so a detour the planner takes in one state and not in a similar one is label noise."""
    plan = list(plan)
    dropped = True
    while dropped:
        dropped = False
        for i in range(len(plan)):
            shorter = plan[:i] + plan[i + 1:]
            try:
                validate(problem, shorter)
            except InvalidPlan:
                continue
            plan, dropped = shorter, True
            break
    return plan


def evaluate_state(domain: SymbolicDomain, objects: dict[str, str], state: Any, facts: Iterable[Atom] = ()) -> frozenset[Atom]:
    """The symbolic state of a continuous state: every ground atom of every testable predicate that holds,
    plus the discovered ``facts`` Θ."""
    atoms = set(facts)
    by_type: dict[str, list[str]] = {}
    for o, t in objects.items():
        by_type.setdefault(t, []).append(o)
    for p in domain.predicates.values():
        if p.discovered or p.holds is None:
            continue
        for args in product(*[by_type.get(t, []) for _, t in p.params]):
            if p.holds(state, *args):
                atoms.add(Atom(p.name, tuple(args)))
    return frozenset(atoms)


def check_literals(domain: SymbolicDomain, literals: Iterable[Literal], state: Any) -> list[Literal]:
    """Literals of testable predicates that do not hold on a continuous ``state`` (discovered ones are skipped)."""
    failed = []
    for lit in literals:
        p = domain.predicates[lit.atom.predicate]
        if p.discovered or p.holds is None:
            continue
        if bool(p.holds(state, *lit.atom.args)) != lit.positive:
            failed.append(lit)
    return failed
