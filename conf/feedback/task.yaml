# structured rollouts feed problems (Q_task) and negatives (D_neg) back
defaults:
  - base_feedback
name: task
