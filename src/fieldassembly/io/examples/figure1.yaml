name: figure1
description: >-
  Like the paper's Figure 1: both parts start far from their assembly angles; an off-centre tab needs two pushes.
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: peg, width: 1.5, height: 1.5, tab_width: 0.6, tab_length: 1.0, tab_offset: 0.3}
    density: 1.0
    pose: [-7.0, -2.0, 2.6]
  inserted:
    shape: {library: slot_block, width: 3.5, height: 3, slot_width: 0.8, slot_depth: 1.1, slot_offset: -0.4}
    density: 1.0
    pose: [6.0, 2.0, -1.9]
assembly:
  inserted_theta: 0.0
  relative_pose: [-1.5, 0.05, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
