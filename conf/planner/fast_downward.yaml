name: fast_downward
search: lama-first  # lama-first | astar-hmax (optimal; timed out on 5 objects) | astar-lmcut (no conditional effects)
shorten: true      # drop actions the plan stays valid without (lama-first detours on 2-object pick2d)
timeout_s: 30
cache_size: 4096   # plans kept by their PDDL text (Fast Downward is deterministic on the same input); 0: none
