name: flat
separate_motion_nets: null
