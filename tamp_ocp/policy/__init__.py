"""Goal-conditioned policies (torch + tensordict only): task policy, motion policy (stage 1 + stage 2), the flat
baseline, their losses, and the hierarchy as one TensorDictSequential."""

from tamp_ocp.policy.classifier import MistakeClassifier, classifier_loss, mistake_targets
from tamp_ocp.policy.heads import choose, head_logits
from tamp_ocp.policy.hierarchical import (
                                         Choose,
                                         CommittedChoiceModule,
                                         CommittedChoose,
                                         choice_module,
                                         flat_policy,
                                         hierarchical_policy,
                                         motion_controls,
                                         motion_policy,
                                         net_from_weights,
                                         task_policy,
)
from tamp_ocp.policy.losses import culprit_heads, head_mask, log_likelihood, motion_loss, negative_loss, task_loss
from tamp_ocp.policy.networks import AffineSelection, FlatPolicyNet, MotionPolicyNet, TaskPolicyNet, mlp
from tamp_ocp.policy.spec import PolicySpec, SelectionTerm, spec_differences

__all__ = ["MistakeClassifier", "classifier_loss", "mistake_targets",
           "PolicySpec", "SelectionTerm", "spec_differences", "TaskPolicyNet", "MotionPolicyNet", "FlatPolicyNet", "AffineSelection", "mlp",
           "task_loss", "negative_loss", "culprit_heads", "motion_loss", "log_likelihood", "head_mask", "head_logits", "choose", "Choose",
           "CommittedChoose", "CommittedChoiceModule", "task_policy",
           "choice_module", "motion_policy", "motion_controls", "net_from_weights", "hierarchical_policy", "flat_policy"]
