name: fast_downward
search: lama-first  # lama-first | astar-lmcut
timeout_s: 30
