"""Strategies compose stage planners: a new kind of stage is a new planner placed in a strategy.

The example stage here is a dwell: after the rotation both half planes hold their part with the
radial field for a fixed time, so a residual centering offset decays further before the push. It
touches only its own planner and the strategy; the other stages come out exactly as in the paper's
strategy, and the execution and the Monte Carlo batch engine run it unchanged.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
import pytest

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import (
    PAPER_STRATEGY,
    CenteringPlanner,
    PlanningState,
    PushPlanner,
    RadialKind,
    RotationPlanner,
    StagePlanner,
    Strategy,
    WorkspaceCheck,
    plan_assembly,
)
from fieldassembly.assembly.problem import ROLES
from fieldassembly.io.scenario import load_example
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials


class DwellKind(StrEnum):
    DWELL = "dwell"


class DwellPlanner(StagePlanner):
    """Hold both parts with their radial fields for ``duration`` time units."""

    def __init__(self, duration: float):
        self.duration = duration

    def plan(self, state: PlanningState) -> None:
        fields = {state.side(r): RadialKind(state.stiffness[r], state.origin(r), hold=True) for r in ROLES}
        state.add_stage(state.stage("dwell", DwellKind.DWELL, fields, {}, "constant", self.duration, state.poses()))


DWELL = Strategy("paper with a dwell", (WorkspaceCheck(), CenteringPlanner(), RotationPlanner(), DwellPlanner(5.0),
                                        PushPlanner()))


@pytest.fixture(scope="module")
def problem():
    return load_example("rectangle_in_slot").to_problem()


def test_the_new_stage_sits_between_the_others_which_are_unchanged(problem):
    paper = plan_assembly(problem)
    dwell = plan_assembly(problem, strategy=DWELL)
    assert [s.name for s in dwell.stages] == ["centering", "rotation", "dwell", "horizontal push"]
    assert dwell.strategy == "paper with a dwell" and dwell.feasible
    others = [s for s in dwell.stages if s.kind != DwellKind.DWELL]
    assert len(others) == len(paper.stages)
    for a, b in zip(paper.stages, others):
        assert a.name == b.name and a.duration == b.duration and a.magnitudes == b.magnitudes
        assert {side: f.parameters for side, f in a.fields.items()} == {side: f.parameters
                                                                        for side, f in b.fields.items()}
    assert [c.name for c in dwell.checks] == [c.name for c in paper.checks]
    assert PAPER_STRATEGY.plan(problem).table() == paper.table()


def test_the_execution_runs_the_new_stage_and_the_assembly_succeeds(problem):
    plan = plan_assembly(problem, strategy=DWELL)
    result = execute(problem, plan)
    assert result.success, result.failure
    assert [s.name for s in result.stages] == ["centering", "rotation", "dwell", "horizontal push"]
    # the dwell holds both parts: their centroids stay at their half plane's origin to the planner's
    # settle residual (settle_fraction 0.1 of the 1e-3 tolerance, plus what the hold leaves of it)
    end = result.stages[2].end_poses
    for role in ROLES:
        c = problem.part(role).centroid_world(end[role])
        assert np.hypot(*(c - problem.workspace.origin(problem.side_of(role)))) < 1e-4


def test_the_batch_engine_runs_the_new_stage_like_the_per_trial_engine(problem):
    plan = plan_assembly(problem, strategy=DWELL)
    spec = MonteCarloSpec(trials=3, seed=4, sensing_error=ErrorModel(1e-4), push_error=ErrorModel(1e-4))
    trials = draw_trials(problem, plan, spec, 0, 3)
    batch = run_batch(problem, plan, trials)
    from fieldassembly.studies.montecarlo.sampling import trial_plan, trial_problem

    for row in range(3):
        ref = execute(trial_problem(problem, trials, row), trial_plan(plan, problem, trials, row))
        for role in ROLES:
            # the batch engine's tolerance against the exact engine (tests/test_montecarlo.py)
            np.testing.assert_allclose(batch.final_poses[role][row], ref.final_poses[role].as_array(), atol=1e-9)
