"""The planner-as-expert: plan → refine each action → execute → check post-conditions → replan."""

from tamp_ocp.tamp.expert import ActionRecord, TampExpert, TampResult, plan_task, solver_options
from tamp_ocp.tamp.report import one_line, result_summary, write_run

__all__ = ["TampExpert", "TampResult", "ActionRecord", "solver_options", "plan_task", "write_run", "result_summary", "one_line"]
