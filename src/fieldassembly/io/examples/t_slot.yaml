name: t_slot
description: >-
  A T enters a stepped T-slot stem first; its bar seats in the head recess (symmetric).
damping: 0.3
workspace: {width: 24.0, height: 10.0}
parts:
  inserting:
    shape: {library: T, bar_thickness: 1.0, bar_height: 2.4, stem_width: 0.8, stem_length: 1.8}
    density: 1.0
    pose: [-7.0, 1.0, 2.0]
  inserted:
    shape: {library: t_slot, width: 5, height: 4, head_width: 2.5, head_depth: 1.0, neck_width: 0.9, neck_depth: 2.0}
    density: 1.0
    pose: [4.0, -1.5, 0.5]
assembly:
  inserted_theta: 0.0
  relative_pose: [0.0, 0.8, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
