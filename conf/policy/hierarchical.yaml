name: hierarchical
separate_motion_nets: false   # one stage-2 network conditioned on the action (pick2d, Appendix A)
