"""Strategies: sequences of stage planners, and :func:`plan_assembly`.

Conventions: ``docs/conventions.md``. A :class:`Strategy` runs its stage planners in order on one
planning state (:mod:`fieldassembly.assembly.planning.stages`), then checks every stage against the
simulation budget. The paper's strategy, :data:`PAPER_STRATEGY`, is: workspace checks, centering,
rotation, push (after a separation stage where the parts do not start one per half plane). A new kind of stage is a new :class:`~fieldassembly.assembly.planning.stages.StagePlanner`
placed in a strategy; the other planners stay as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fieldassembly.assembly.planning.fast import CenterAndTurnPlanner
from fieldassembly.assembly.planning.plan import AssemblyPlan, PlannerSettings, StagePlan
from fieldassembly.assembly.planning.push import PushPlanner
from fieldassembly.assembly.planning.separation import SeparationPlanner
from fieldassembly.assembly.planning.stages import (
    CenteringPlanner,
    PlanningState,
    RotationPlanner,
    StagePlanner,
    WorkspaceCheck,
)
from fieldassembly.assembly.problem import ROLES, AssemblyProblem
from fieldassembly.errors import PlanningError

__all__ = ["Strategy", "PAPER_STRATEGY", "FAST_STRATEGY", "STRATEGIES", "plan_assembly", "STAGE_BUDGET", "stage_time_scales",
           "check_simulation_budget"]

STAGE_BUDGET = 1e4
"""Largest stage duration, in units of the stage's fastest time scale, that a plan may ask for.

The fastest time scale is the shortest of the damping time rho/k, the radial or curl period
sqrt(rho/beta) and the profile's tau, over both parts. The integrator needs one to three steps per
such unit (the built-in examples' stages last 20 to 70 units), so the budget bounds the simulation
work of every stage to a few tens of thousands of steps (``docs/scenario.md``, Limits).
"""


def stage_time_scales(problem: AssemblyProblem, stage: StagePlan) -> dict[str, float]:
    """The rates (1/time) of a stage's dynamics for both parts: damping, stiffness and profile.

    Returns a mapping from a description (``"k/rho (inserting)"``, ``"sqrt(beta_r/rho) (inserted)"``,
    ``"1/tau (inserting)"``) to the rate.
    """
    rates = {}
    for role in ROLES:
        rho = problem.part(role).density
        rates[f"k/rho ({role})"] = problem.damping / rho
        kind = stage.fields[stage.side_of(role)]
        rates.update({f"{name} ({role})": rate for name, rate in kind.rates(rho).items()})
    return rates


def check_simulation_budget(problem: AssemblyProblem, stage: StagePlan) -> None:
    """Raise PlanningError when a stage lasts more than :data:`STAGE_BUDGET` of its fastest time scale."""
    rates = stage_time_scales(problem, stage)
    name, fastest = max(rates.items(), key=lambda item: item[1])
    units = stage.duration * fastest
    if not (math.isfinite(stage.duration) and math.isfinite(units)) or units > STAGE_BUDGET:
        raise PlanningError(
            f"stage '{stage.name}': it would last {stage.duration:.3g} time units, {units:.3g} times its fastest "
            f"time scale ({name} = {fastest:.3g}); the budget is {STAGE_BUDGET:g}: the damping, densities, "
            "field magnitudes and planner time scales are too far apart to simulate")


@dataclass(frozen=True)
class Strategy:
    """A named sequence of stage planners.

    Attributes
    ----------
    name : str
    planners : tuple of StagePlanner
        Run in order on one :class:`~fieldassembly.assembly.planning.stages.PlanningState`.
    """

    name: str
    planners: tuple[StagePlanner, ...]

    def __post_init__(self) -> None:
        for i, p in enumerate(self.planners):
            if not isinstance(p, StagePlanner):
                raise PlanningError(f"Strategy.planners[{i}]: expected a StagePlanner, got {type(p).__name__}")

    def plan(self, problem: AssemblyProblem, settings: PlannerSettings | None = None) -> AssemblyPlan:
        """Plan ``problem``: run every stage planner, then check the simulation budget of every stage."""
        state = PlanningState.start(problem, settings or PlannerSettings())
        for planner in self.planners:
            planner.plan(state)
        for stage in state.stages:
            check_simulation_budget(problem, stage)
        return state.result(self.name)


PAPER_STRATEGY = Strategy("paper", (SeparationPlanner(), WorkspaceCheck(), CenteringPlanner(), RotationPlanner(),
                                    PushPlanner()))
"""The paper's strategy (sections 1.3 and 3): center, turn, then one or two pushes; first, where the parts do not
start one per half plane, the part separation of section 5 (:class:`SeparationPlanner`: no stage otherwise)."""

FAST_STRATEGY = Strategy("fast", (SeparationPlanner(), WorkspaceCheck(), CenterAndTurnPlanner(),
                                  PushPlanner(at_bound=True)))
"""Centering and rotation at once, P1 centred on its line, then the final push at the force bound
(``docs/strategies.md``, "The fast strategy"); first, as in the paper's, the part separation where the parts do not
start one per half plane."""

STRATEGIES = {"paper": PAPER_STRATEGY, "fast": FAST_STRATEGY}
"""The strategies ``planner.strategy`` names."""


def plan_assembly(problem: AssemblyProblem, settings: PlannerSettings | None = None,
                  strategy: Strategy | None = None) -> AssemblyPlan:
    """Plan the stages for both parts.

    Parameters
    ----------
    problem : AssemblyProblem
    settings : PlannerSettings, optional
    strategy : Strategy, optional
        The sequence of stage planners (default: the one ``settings.strategy`` names, the paper's by default).

    Returns
    -------
    AssemblyPlan
        Always returned; ``feasible`` is False (with ``reason``) when a check fails and cannot be
        repaired by a free parameter.

    Raises
    ------
    PlanningError
        When the problem itself is inconsistent (see :class:`~fieldassembly.assembly.problem.AssemblyProblem`)
        or a stage would exceed the simulation budget (:data:`STAGE_BUDGET`).
    """
    if not isinstance(problem, AssemblyProblem):
        raise PlanningError(f"problem: expected an AssemblyProblem, got {type(problem).__name__}")
    settings = settings or PlannerSettings()
    return (strategy or STRATEGIES[settings.strategy]).plan(problem, settings)
