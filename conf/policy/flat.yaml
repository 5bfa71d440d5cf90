# the flat baseline: observation + goal to controls (takes feedback=none only)
defaults:
  - base_policy
name: flat
