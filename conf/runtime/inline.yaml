name: inline        # every worker in one process, round-robin
torch_threads: 1    # the networks are small: more threads only contend with the simulator and the solver (and with other runs)
