"""fieldassembly: plan, simulate and verify two-part assembly with programmable force fields.

Conventions (frames, units, state layout, the paper's symbols, argument order, layers):
``docs/conventions.md``.
"""

from fieldassembly.dynamics import (
    IntegratorSettings,
    MultiTrajectory,
    OverlapReport,
    Trajectory,
    simulate,
    simulate_many,
)
from fieldassembly.errors import (
    FieldAssemblyError,
    InvalidFieldError,
    InvalidGeometryError,
    MonteCarloError,
    OutputError,
    PlanningError,
    ScenarioError,
    SimulationError,
    StoreError,
    UncertaintyError,
)
from fieldassembly.execution import ExecutionResult, execute
from fieldassembly.geometry import Part, Pose, wrap_angle
from fieldassembly.judge import AssemblyErrors, FailureCause, judge
from fieldassembly.planning import (
    PAPER_STRATEGY,
    AssemblyPlan,
    FieldKind,
    PlannerSettings,
    StageKind,
    StagePlanner,
    Strategy,
    plan_assembly,
)
from fieldassembly.problem import AssemblyProblem, AssemblySpec, Role, Side, Tolerance, Workspace
from fieldassembly.scenario import Scenario, load_example, load_scenario
from fieldassembly.shapes import make_shape
from fieldassembly.version import __version__

__all__ = [
    "Part",
    "Pose",
    "wrap_angle",
    "make_shape",
    "Role",
    "Side",
    "AssemblyProblem",
    "AssemblySpec",
    "Workspace",
    "Tolerance",
    "PlannerSettings",
    "AssemblyPlan",
    "StageKind",
    "FieldKind",
    "StagePlanner",
    "Strategy",
    "PAPER_STRATEGY",
    "plan_assembly",
    "execute",
    "ExecutionResult",
    "AssemblyErrors",
    "FailureCause",
    "judge",
    "Scenario",
    "load_scenario",
    "load_example",
    "simulate",
    "simulate_many",
    "Trajectory",
    "MultiTrajectory",
    "OverlapReport",
    "IntegratorSettings",
    "FieldAssemblyError",
    "InvalidGeometryError",
    "InvalidFieldError",
    "SimulationError",
    "PlanningError",
    "UncertaintyError",
    "MonteCarloError",
    "StoreError",
    "ScenarioError",
    "OutputError",
    "__version__",
]
