"""Motion uncertainty (section 4): C-space of the final push, goal kernel, preimage and guarantee.

Conventions (frames, units, the paper's symbols): ``docs/conventions.md``.

* :mod:`~fieldassembly.studies.uncertainty.model`: the uncertainty model ``(r, phi, eps, mu)`` and the
  propagation of its sources to the start of the final push;
* :mod:`~fieldassembly.studies.uncertainty.cspace`: the robot enlarged for orientation uncertainty, the
  C-obstacle (by the Minkowski sums of :mod:`fieldassembly.geometry.polygons`), the goal region and its
  kernel, and the size difference rate;
* :mod:`~fieldassembly.studies.uncertainty.backprojection`: Erdmann's backprojection under the
  generalized damper and the guarantee check;
* :mod:`~fieldassembly.studies.uncertainty.pointrobot`: an event-driven point-robot damper simulator, the
  independent check of the backprojection.

A planner calls :func:`build_cspace` and then :func:`analyze_final_push`.
"""

from fieldassembly.studies.uncertainty.backprojection import (
    Backprojection,
    backproject,
    compute_backprojection,
    direction_vector,
)
from fieldassembly.studies.uncertainty.cones import BoundaryPiece, EdgeContact
from fieldassembly.studies.uncertainty.cspace import (
    CSpace,
    EnlargedRobot,
    build_cspace,
    c_obstacle,
    classify_assembly,
    enlarge_robot,
    erode,
    goal_kernel,
    paper_box,
    robot_polygon,
    size_difference_rate,
)
from fieldassembly.studies.uncertainty.guarantee import (
    FinalPushAnalysis,
    Guarantee,
    analyze_final_push,
    check_guarantee,
)
from fieldassembly.studies.uncertainty.model import (
    CenteringResidual,
    Contribution,
    CurlDrift,
    PropagatedUncertainty,
    PushError,
    RotationError,
    UncertaintyModel,
    UncertaintySources,
    centering_residual,
    combine_contributions,
    curl_drift,
    propagate_uncertainty,
    push_error,
    rotation_error,
)
from fieldassembly.studies.uncertainty.pointrobot import (
    PointRobotRun,
    PointRobotWorld,
    sample_cone_directions,
    simulate_point_robot,
)

__all__ = [
    # model
    "UncertaintyModel",
    "Contribution",
    "RotationError",
    "rotation_error",
    "PushError",
    "push_error",
    "CenteringResidual",
    "centering_residual",
    "CurlDrift",
    "curl_drift",
    "UncertaintySources",
    "PropagatedUncertainty",
    "combine_contributions",
    "propagate_uncertainty",
    # C-space
    "robot_polygon",
    "EnlargedRobot",
    "enlarge_robot",
    "paper_box",
    "c_obstacle",
    "erode",
    "goal_kernel",
    "size_difference_rate",
    "classify_assembly",
    "CSpace",
    "build_cspace",
    # backprojection
    "direction_vector",
    "EdgeContact",
    "BoundaryPiece",
    "Backprojection",
    "backproject",
    "compute_backprojection",
    "Guarantee",
    "check_guarantee",
    "FinalPushAnalysis",
    "analyze_final_push",
    # point robot
    "PointRobotRun",
    "PointRobotWorld",
    "simulate_point_robot",
    "sample_cone_directions",
]
