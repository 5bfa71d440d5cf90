"""How workers run: ``inline`` (one process, round-robin). The Ray runtime is not built yet."""

from tamp_ocp.runtime.evaluation import evaluate, motion_policy_from_checkpoint, policy_from_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, InlineRuntime

RUNTIMES = ("inline",)

__all__ = ["InlineRuntime", "CHECKPOINT", "evaluate", "policy_from_checkpoint", "motion_policy_from_checkpoint", "RUNTIMES"]
