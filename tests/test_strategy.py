"""Strategies compose stage planners: a new kind of stage is a new planner placed in a strategy.

The example stage here is a dwell: after the rotation both half planes hold their part with the
radial field for a fixed time, so a residual centering offset decays further before the push. It
touches only its own planner and the strategy; the other stages come out exactly as in the paper's
strategy, and the execution and the Monte Carlo batch engine run it unchanged.
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np
import pytest
from scipy import integrate, optimize

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import (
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


# ----------------------------------------------------------------------------------------------
# Hand references for the default example (rectangle_in_slot.yaml): k = 0.3, rho = 1 for both parts,
# a 20 x 10 workspace (origins (-5, 0) and (5, 0)), radial stiffness 1, tau = 1 for the curls and
# the push, settle tolerances 0.1 of the 1e-3 tolerances (PlannerSettings.settle_fraction).
# ----------------------------------------------------------------------------------------------

K, RHO, TAU, SETTLE_TOL = 0.3, 1.0, 1.0, 1e-4
G = TAU * (math.pi / 2 - 1)  # integral of the FadeOut profile (docs/notes.md)


def first_order_settle_time(magnitude: float) -> float:
    """When the rest of a FadeOut response ``u'' + a u' = m g(t)`` stays under SETTLE_TOL (a = k / rho).

    Independent quadrature: the rate at the end T = tau pi/2 of the profile is
    ``m \\int_0^T e^{-a (T - s)} g(s) ds``; afterwards it decays as e^{-a t}, so the rest of the
    displacement is rate / a, and it falls to the tolerance ``ln(rest / tol) / a`` later.
    """
    a, end = K / RHO, TAU * math.pi / 2
    rate = magnitude / RHO * integrate.quad(lambda s: math.exp(-a * (end - s)) * (1 - math.sin(s / TAU)), 0.0, end,
                                            epsabs=1e-15, epsrel=1e-13)[0]
    return end + math.log(abs(rate) / a / SETTLE_TOL) / a


def centering_settle_time(offset: float, beta: float = 1.0) -> float:
    """Brute force: the last time |x| > SETTLE_TOL for ``rho x'' + k x' + beta x = 0`` from rest at offset.

    x(t) from docs/notes.md (eq. 9 corrected, with stiffness beta), sampled every 1e-3 and refined by brentq.
    """
    root = math.sqrt(4 * RHO * beta - K * K)
    lam = root / (2 * RHO)
    x = lambda t: offset * np.exp(-K * t / (2 * RHO)) * (np.cos(lam * t) + K / root * np.sin(lam * t))
    t = np.arange(0.0, 400.0, 1e-3)
    last = np.flatnonzero(np.abs(x(t)) > SETTLE_TOL)[-1]
    return optimize.brentq(lambda s: abs(x(s)) - SETTLE_TOL, t[last], t[last + 1], xtol=1e-13)


def farthest_centroid(part, theta: float, bounds, origin) -> float:
    """The centroid farthest from the origin that keeps the part (turned by theta) inside bounds."""
    c, s = math.cos(theta), math.sin(theta)
    rel = (part.vertices_local - part.centroid) @ np.array([[c, -s], [s, c]]).T
    xs = (bounds[0] - rel[:, 0].min(), bounds[1] - rel[:, 0].max())
    ys = (bounds[2] - rel[:, 1].min(), bounds[3] - rel[:, 1].max())
    return max(math.hypot(x - origin[0], y - origin[1]) for x in xs for y in ys)


def test_the_new_stage_sits_between_the_others_which_keep_their_closed_forms(problem):
    plan = plan_assembly(problem, strategy=DWELL)
    assert plan.strategy == "paper with a dwell" and plan.feasible
    assert [s.name for s in plan.stages] == ["centering", "rotation", "dwell", "horizontal push"]
    centering, rotation, dwell, push = plan.stages
    # centering: beta_r = 1 in both half planes, for the settle time of the worst start the half plane
    # allows (P1 the 3 x 1 bar at its sensed 0.9 in the left half, P2 the slot block at 2.5 in the right)
    assert centering.magnitudes == {"beta_r1": 1.0, "beta_r2": 1.0}
    worst = [farthest_centroid(problem.inserting, 0.9, (-10.0, 0.0, -5.0, 5.0), (-5.0, 0.0)),
             farthest_centroid(problem.inserted, 2.5, (0.0, 10.0, -5.0, 5.0), (5.0, 0.0))]
    assert centering.duration == pytest.approx(max(map(centering_settle_time, worst)), rel=1e-9)
    # rotation, eq. 15 inverted: beta = turn k / G, turning 0.9 -> 0 and 2.5 -> 0; settled by quadrature
    betas = (-0.9 * K / G, -2.5 * K / G)
    assert rotation.magnitudes == pytest.approx({"beta_1": betas[0], "beta_2": betas[1]}, rel=1e-14)
    assert rotation.duration == pytest.approx(max(map(first_order_settle_time, betas)), rel=1e-9)
    # the dwell as its planner wrote it: 5 time units of radial holds about both origins
    assert dwell.duration == 5.0
    assert {str(side): (str(f), f.parameters) for side, f in dwell.fields.items()} == {
        "left": ("radial hold", {"beta_r": 1.0, "center": [-5.0, 0.0]}),
        "right": ("radial hold", {"beta_r": 1.0, "center": [5.0, 0.0]})}
    # the push, eq. 17 inverted: gamma = d k / G. P2 (a 4 x 3 block less a 1.5 x 1.2 slot at its
    # left face) has its centroid at x = (12 * 2 - 1.8 * 0.75) / 10.2 = 2.2206 in its frame; centred on
    # (5, 0) its frame is at x = 5 - 2.2206, P1's frame 2 left of that and P1's centroid 1.5 right of
    # its frame: d = 5 - 2.2206 - 2 + 1.5 + 5 = 7.2794 from the left origin. The dwell keeps P1 there,
    # so the push is the paper strategy's
    d = 5.0 - (12 * 2 - 1.8 * 0.75) / 10.2 - 2.0 + 1.5 + 5.0
    assert push.magnitudes == pytest.approx({"gamma_x": d * K / G}, rel=1e-14)
    assert push.duration == pytest.approx(first_order_settle_time(d * K / G), rel=1e-9)
    assert plan.total_duration == pytest.approx(sum(s.duration for s in plan.stages), rel=1e-15)
    # the dwell adds no check: the paper strategy's, as its planners name them
    assert [c.name for c in plan.checks] == [
        "workspace (inserting part turns in its half plane)", "workspace (inserted part turns in its half plane)",
        "workspace (targets inside)", "centering overshoot (inserting)", "centering overshoot (inserted)",
        "active push phase", "approach path"]
    assert all(c.passed and not c.adjusted for c in plan.checks)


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
