"""Symbolic layer and task planners (imports nothing from ``robot``)."""

from tamp_ocp.task.pddl import to_pddl
from tamp_ocp.task.planner import FastDownwardPlanner, make_planner
from tamp_ocp.task.symbolic import (
                                    ActionSchema,
                                    Atom,
                                    ForallWhen,
                                    GroundAction,
                                    Literal,
                                    Plan,
                                    Predicate,
                                    Problem,
                                    SymbolicDomain,
                                    apply,
                                    check_literals,
                                    eliminate_redundant_actions,
                                    evaluate_state,
                                    ground_actions,
                                    ground_literals,
                                    lit,
                                    missing_literals,
                                    neg,
                                    validate,
)

__all__ = ["ActionSchema", "Atom", "ForallWhen", "GroundAction", "Literal", "Plan", "Predicate", "Problem",
           "SymbolicDomain", "apply", "check_literals", "eliminate_redundant_actions", "evaluate_state", "ground_actions",
           "ground_literals", "lit", "neg", "missing_literals", "validate", "to_pddl", "FastDownwardPlanner", "make_planner"]
