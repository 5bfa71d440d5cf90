name: flat
separate_motion_nets: null
flat_hidden: [96, 96]
