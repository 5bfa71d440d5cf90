"""How workers run: ``inline`` (one process, round-robin) and ``ray`` (actors; ``tamp_ocp.runtime.ray_runtime``,
imported only when chosen so the inline path does not start Ray)."""

from tamp_ocp.runtime.checkpoints import load_checkpoint
from tamp_ocp.runtime.evaluation import evaluate, evaluate_held_out, motion_policy_from_checkpoint, policy_from_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, InlineRuntime

__all__ = ["InlineRuntime", "CHECKPOINT", "evaluate", "evaluate_held_out", "policy_from_checkpoint", "motion_policy_from_checkpoint", "load_checkpoint",
           "RUNTIMES"]
