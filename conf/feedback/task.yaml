# structured rollouts feed problems (Q_task) and negatives (D_neg) back
name: task
motion_init: false
structured_rollouts: true
random: false       # true: the report's "random task feedback" baseline (random visited states to Q_task)
