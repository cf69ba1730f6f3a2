name: rectangle_pair
description: >-
  A symmetric pair of rectangles: P1 is pushed flush against the left face of P2 (one push).
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: rectangle, width: 3, height: 1}
    pose: [-6.0, 1.5, 0.7]
  inserted:
    shape: {library: rectangle, width: 3, height: 1}
    pose: [4.5, -1.0, -1.2]
assembly:
  inserted_theta: 0.0
  relative_pose: [-3.0, 0.0, 0.0]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
