"""PDDL export of any :class:`~tamp_ocp.task.symbolic.Problem` (the text the planner backends consume)."""

from __future__ import annotations

from tamp_ocp.task.symbolic import ActionSchema, Problem, SymbolicDomain


def _params(params) -> str:
    return " ".join(f"{v} - {t}" for v, t in params)


def _conj(literals) -> str:
    items = [str(lit) for lit in literals]
    return "(and " + " ".join(items) + ")" if items else "(and)"


def _action(a: ActionSchema) -> str:
    effects = [str(lit) for lit in a.post if not lit.positive] + [str(lit) for lit in a.post if lit.positive]
    for cw in a.conditional:
        effects.append(f"(forall ({cw.var} - {cw.type}) (when {cw.condition} {_conj(cw.effects)}))")
    return (f"  (:action {a.name}\n    :parameters ({_params(a.params)})\n"
            f"    :precondition {_conj(a.pre)}\n    :effect (and {' '.join(effects)}))")


def domain_to_pddl(domain: SymbolicDomain) -> str:
    preds = " ".join(f"({p.name}{' ' + _params(p.params) if p.params else ''})" for p in domain.predicates.values())
    reqs = ":strips :typing :negative-preconditions :conditional-effects :universal-preconditions"
    actions = "\n".join(_action(a) for a in domain.actions.values())
    return (f"(define (domain {domain.name})\n  (:requirements {reqs})\n  (:types {' '.join(domain.types)})\n"
            f"  (:predicates {preds})\n{actions})\n")


def problem_to_pddl(problem: Problem) -> str:
    by_type: dict[str, list[str]] = {}
    for o, t in problem.objects.items():
        by_type.setdefault(t, []).append(o)
    objects = " ".join(f"{' '.join(os)} - {t}" for t, os in by_type.items())
    init = " ".join(sorted(str(a) for a in problem.init))
    return (f"(define (problem {problem.name}) (:domain {problem.domain.name})\n  (:objects {objects})\n"
            f"  (:init {init})\n  (:goal {_conj(problem.goal)}))\n")


def to_pddl(problem: Problem) -> tuple[str, str]:
    """(domain text, problem text)."""
    return domain_to_pddl(problem.domain), problem_to_pddl(problem)
