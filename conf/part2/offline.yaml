# Part 2, offline (report 2.3.3): the states a person marked are planned first
#   python run.py part2=offline part2.labels=out/e/labels.jsonl     (python -m viz --label writes them)
defaults:
  - base_part2
name: offline
