"""The assembly planner: plan types, stage planners and strategies (paper sections 1.3 and 3).

Conventions: ``docs/conventions.md``. :func:`plan_assembly` runs a :class:`Strategy` (by default
the paper's: centering, rotation, push) and returns an :class:`AssemblyPlan` that carries, for a
plan that cannot succeed, its reason.
"""

from fieldassembly.assembly.planning.kinds import (
    CurlKind,
    Dock,
    DockKind,
    FieldGains,
    FieldKind,
    NoField,
    PushKind,
    RadialHold,
    RadialKind,
)
from fieldassembly.assembly.planning.plan import (
    AssemblyPlan,
    PartMotion,
    PlanCheck,
    PlannerSettings,
    StageKind,
    StagePlan,
)
from fieldassembly.assembly.planning.push import PushPlanner
from fieldassembly.assembly.planning.separation import SeparationPlanner, needs_separation, separating_lines
from fieldassembly.assembly.planning.stages import (
    GEOMETRY_RTOL,
    CenteringPlanner,
    PartStage,
    PlanningState,
    RotationPlanner,
    StagePlanner,
    WorkspaceCheck,
    design_centering,
    design_push,
    design_rotation,
)
from fieldassembly.assembly.planning.bounds import LowerBound, total_time_lower_bound
from fieldassembly.assembly.planning.fast import CenterAndTurnPlanner
from fieldassembly.assembly.planning.strategy import (
    FAST_STRATEGY,
    PAPER_STRATEGY,
    STRATEGIES,
    STAGE_BUDGET,
    Strategy,
    check_simulation_budget,
    plan_assembly,
    stage_time_scales,
)

__all__ = [
    "AssemblyPlan",
    "StagePlan",
    "PartMotion",
    "NoField",
    "RadialKind",
    "CurlKind",
    "PushKind",
    "DockKind",
    "Dock",
    "RadialHold",
    "FieldGains",
    "PlanCheck",
    "PlannerSettings",
    "StageKind",
    "FieldKind",
    "PlanningState",
    "StagePlanner",
    "WorkspaceCheck",
    "CenteringPlanner",
    "RotationPlanner",
    "PushPlanner",
    "SeparationPlanner",
    "needs_separation",
    "separating_lines",
    "PartStage",
    "design_centering",
    "design_rotation",
    "design_push",
    "Strategy",
    "PAPER_STRATEGY",
    "FAST_STRATEGY",
    "STRATEGIES",
    "CenterAndTurnPlanner",
    "LowerBound",
    "total_time_lower_bound",
    "plan_assembly",
    "STAGE_BUDGET",
    "stage_time_scales",
    "check_simulation_budget",
    "GEOMETRY_RTOL",
]
