name: inline        # every worker in one process, round-robin
