# Part 2, online with the mistake classifier (report 2.4.3): as online, and a classifier trained on the marks ranks
# the states of every new rollout; its likeliest pre-mistake states are planned after the marked ones.
#   python run.py part2=online_classifier feedback=full hydra.run.dir=out/p2c
defaults:
  - base_part2
name: online_classifier
