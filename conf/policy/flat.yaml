name: flat
separate_motion_nets: null
flat_hidden: [96, 96]
flat_lr: null                 # Adam learning rate; null: Appendix A's 2e-4
