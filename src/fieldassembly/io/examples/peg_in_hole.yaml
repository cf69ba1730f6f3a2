name: peg_in_hole
description: >-
  A symmetric peg in a hole: a tabbed peg enters a slot with 0.05 clearance per side (precise assembly).
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: peg, width: 2, height: 2, tab_width: 1.0, tab_length: 1.2}
    density: 1.0
    pose: [-4.0, -0.5, -2.2]
  inserted:
    shape: {library: slot_block, width: 4, height: 3, slot_width: 1.1, slot_depth: 1.3}
    density: 1.0
    pose: [4.5, -1.5, 1.0]
assembly:
  inserted_theta: 0.0
  relative_pose: [-2.0, 0.5, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
uncertainty:                  # r, phi and eps propagated from these source bounds through the plan
  sources:
    sensing_error: 0.001
    beta_relative_error: 0.0005
    gamma_relative_error: 0.0005
    damping_relative_error: 0.0005
