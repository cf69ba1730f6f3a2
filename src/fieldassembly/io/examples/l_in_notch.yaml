name: l_in_notch
description: >-
  An L turned a quarter turn clockwise hooks its bar into the corner notch of a block (asymmetric, two pushes).
damping: 0.4
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    shape: {library: L, width: 2.5, height: 3, thickness: 1}
    density: 1.0
    pose: [-5.0, 0.5, 0.3]
  inserted:
    shape: {library: notch_block, width: 4, height: 3, notch_width: 2, notch_depth: 1.05}
    density: 1.0
    pose: [5.0, -2.0, 0.8]
assembly:
  inserted_theta: 0.0
  relative_pose: [-1.0, 2.975, -1.5707963267948966]
tolerance: {position: 1.0e-3, orientation: 1.0e-3}
