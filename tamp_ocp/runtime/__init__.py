"""How workers run: ``inline`` (one process, round-robin). The Ray runtime is not built yet."""

from tamp_ocp.runtime.evaluation import evaluate, policy_from_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, InlineRuntime

RUNTIMES = ("inline",)

__all__ = ["InlineRuntime", "CHECKPOINT", "evaluate", "policy_from_checkpoint", "RUNTIMES"]
