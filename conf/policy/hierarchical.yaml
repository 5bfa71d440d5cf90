name: hierarchical
separate_motion_nets: null    # null: the domain's choice (Appendix A): one network conditioned on the action for pick2d, one per action for robosuite
