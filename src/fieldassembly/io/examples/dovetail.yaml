name: dovetail
description: >-
  A tapered dovetail slides into its socket with 0.05 clearance at each flank (symmetric, precise).
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: dovetail, width: 2, height: 3, tail_length: 1.5, tail_root: 1.6, tail_tip: 1.0}
    density: 1.0
    pose: [-4.5, 0.0, -0.6]
  inserted:
    shape: {library: dovetail_socket, width: 4, height: 3, depth: 1.5, mouth: 1.7, bottom: 1.1}
    density: 1.0
    pose: [6.0, 0.5, 2.2]
assembly:
  inserted_theta: 0.0
  relative_pose: [-2.0, 0.0, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
uncertainty:                  # section 4 at the final push (precise assembly)
  position_uncertainty: 0.005
  orientation_uncertainty: 0.001
  velocity_uncertainty: 0.002
