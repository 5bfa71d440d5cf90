"""The report's parallel nodes as worker loops: PolicyTrainer (Alg. 1), TaskPlanner (Alg. 2), MotionPlanner
(Alg. 3), ProblemSampler with Q_task; the same classes serve the inline and the Ray runtimes."""

from tamp_ocp.workers.labels import (
                                    LabelFile,
                                    LabelsError,
                                    ScriptedLabeller,
                                    SegmentCursor,
                                    label_dataset,
                                    label_row,
                                    labelled_problems,
                                    mark_rows,
                                    write_rollout_file,
)
from tamp_ocp.workers.part2 import PART2_COUNTS, Labelling, LiveRollouts, MistakeSampling, Part2Online, PolicyRollout, RolloutQueue, make_part2
from tamp_ocp.workers.planner_labels import LABEL_COUNTS, PlannerLabeller, label_counts
from tamp_ocp.workers.planning import (
                                    ORIGIN_COUNTS,
                                    ORIGINS,
                                    MotionPlanner,
                                    MotionStats,
                                    ProblemItem,
                                    ProblemSampler,
                                    TaskPlanner,
                                    initialize_from_policy,
                                    motion_rows,
                                    policy_initializer,
                                    policy_rollout,
                                    state_as_problem,
                                    task_rows,
)
from tamp_ocp.workers.queues import PriorityQueue, QueueFull
from tamp_ocp.workers.rollouts import ROLLOUT_COUNTS, Decision, StructuredPolicy, StructuredRollout, count_columns, structured_step
from tamp_ocp.workers.training import PolicyTrainer, published_weights

__all__ = ["LabelFile", "LabelsError", "ScriptedLabeller", "SegmentCursor", "label_dataset", "label_row", "labelled_problems", "mark_rows",
           "write_rollout_file", "PART2_COUNTS", "Labelling", "LiveRollouts", "MistakeSampling", "Part2Online", "PolicyRollout", "RolloutQueue",
           "make_part2",
           "published_weights", "LABEL_COUNTS", "PlannerLabeller", "label_counts", "ROLLOUT_COUNTS", "count_columns", "Decision", "StructuredPolicy",
           "StructuredRollout", "structured_step", "PriorityQueue", "QueueFull", "ProblemItem", "ORIGINS", "ORIGIN_COUNTS",
           "ProblemSampler", "TaskPlanner", "MotionPlanner", "MotionStats",
           "PolicyTrainer", "initialize_from_policy", "policy_initializer", "motion_rows", "task_rows", "policy_rollout", "state_as_problem"]
