# the PPO baseline (report 1.4.3: Stable Baselines' PPO with its defaults) on the same env; takes feedback=none only
#   python run.py policy=ppo budget.minutes=60 hydra.run.dir=out/ppo1
defaults:
  - base_policy
name: ppo
ppo: {}
