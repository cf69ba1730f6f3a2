name: realistic_array
description: >-
  A starting point for real arrays: a tabbed peg into a slot block off centre (two pushes, a flush seat), with
  gains 5 % off, damping 5 % off, pushes 0.5 degrees askew and a sensing error of 2e-4, run closed loop.
damping: 0.3                  # k, viscous damping per unit area
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:                  # P1
    shape: {library: peg, width: 2, height: 1.6, tab_width: 0.8, tab_length: 1.0}
    density: 1.0
    pose: [-5.0, 1.5, 0.8]
  inserted:                   # P2
    shape: {library: slot_block, width: 4, height: 3, slot_width: 0.9, slot_depth: 1.1, slot_offset: 0.5}
    density: 1.0
    pose: [4.5, -1.0, -0.6]
assembly:
  inserted_theta: 0.0
  relative_pose: [-2.0, 1.2, 0.0]    # P1's frame in P2's frame when assembled: the tab in the slot, the body on the face
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
contact: {enabled: true, friction: 0.2, restitution: 0.0}
feedback:                     # sense between the stages and correct (docs/feedback.md)
  sense_after: [centering, rotation, push]
  sensing_error: {distribution: gaussian, position: 2.0e-4, orientation: 2.0e-4}
  max_corrections: 3
monte_carlo:                  # the array's errors (docs/montecarlo.md)
  trials: 1000
  seed: 2026
  initial_positions: uniform
  sensing_error: {distribution: gaussian, scale: 2.0e-4}
  field_error: {distribution: gaussian, radial: 0.05, curl: 0.05, push: 0.05}
  damping_error: {distribution: gaussian, scale: 0.05}
  push_direction_error: {distribution: gaussian, scale: 0.008727}   # 0.5 degrees
