name: asymmetric_pair
description: >-
  An asymmetric pair as in the paper's Figure 3(b): the slot is off centre, so P1 is pushed up, then across.
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: rectangle, width: 2.5, height: 0.8}
    density: 1.0
    pose: [-5.5, 1.0, 1.3]
  inserted:
    shape: {library: slot_block, width: 4, height: 3, slot_width: 1.2, slot_depth: 1.5, slot_offset: 0.6}
    density: 1.0
    pose: [4.0, -2.5, -0.4]
assembly:
  inserted_theta: 0.0
  relative_pose: [-1.0, 1.7, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
