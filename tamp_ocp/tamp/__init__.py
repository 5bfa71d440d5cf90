"""The planner-as-expert: plan → refine each action → execute → check post-conditions → replan."""

from tamp_ocp.tamp.expert import ActionRecord, TampExpert, TampResult

__all__ = ["TampExpert", "TampResult", "ActionRecord"]
