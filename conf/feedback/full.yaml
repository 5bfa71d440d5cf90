# both loops: motion and task feedback
defaults:
  - base_feedback
name: full
