# Part 2, online (report 2.4.3): the structured rollouts go to a labeller while the run trains; the states it marks
# are planned first. A person labels with `python -m viz --label RUN`; part2.labeller=scripted plays the person.
#   python run.py part2=online feedback=full hydra.run.dir=out/p2
defaults:
  - base_part2
name: online
