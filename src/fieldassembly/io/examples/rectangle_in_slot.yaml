name: rectangle_in_slot
description: >-
  The default: a 3 x 1 bar slides into the slot of a block (a symmetric pair, one push).
damping: 0.3                  # k, viscous damping per unit area
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:                  # P1
    vertices: [[0, 0], [3, 0], [3, 1], [0, 1]]
    density: 1.0
    pose: [-6.5, 2.0, 0.9]    # true initial pose; the planner sees only the angle
    sensed_theta: 0.9
  inserted:                   # P2
    shape: {library: slot_block, width: 4, height: 3, slot_width: 1.2, slot_depth: 1.5}
    density: 1.0
    pose: [5.0, -1.0, 2.5]
assembly:
  inserted_theta: 0.0
  relative_pose: [-2.0, 1.0, 0.0]   # P1's frame in P2's frame when assembled
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
uncertainty:                  # section 4 at the final push (gross assembly; the disk fits in the tolerance)
  position_uncertainty: 5.0e-4  # r
  orientation_uncertainty: 5.0e-4   # phi
  velocity_uncertainty: 2.0e-5  # eps
  friction: 0.0               # mu
feedback:                     # sense between the stages and correct (docs/feedback.md); delete it to run open loop
  sensing_error: {distribution: gaussian, position: 2.0e-4, orientation: 2.0e-4}
  max_corrections: 3
