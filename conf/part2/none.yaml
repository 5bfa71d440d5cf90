# Part 2 of the report not used (the schema default)
defaults:
  - base_part2
