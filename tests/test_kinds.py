"""Field kinds are objects: a new kind written here runs through the planner's stages, the execution, the
batch engine and the viewer without touching them, and an unknown kind is an error, never a no-op.

The new kind is a *constant* push ``gamma n`` switched on at ``start`` (no fade-out). Its closed form, from
rest-or-moving ``(x0, v0)`` under damping rate ``a``, is the hand derivation of ``x'' + a x' = c`` for
``t > start`` (``c = gamma / rho``): ``x = x0 + v0 (1 - e^{-a t}) / a + c (s / a - (1 - e^{-a s}) / a²)`` with
``s = max(t - start, 0)``, and ``v = v0 e^{-a t} + c (1 - e^{-a s}) / a``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from fieldassembly.app.viz.viewer import build_viewer_data
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import (
    PAPER_STRATEGY,
    FieldKind,
    NoField,
    PlanningState,
    RadialKind,
    StagePlan,
    StagePlanner,
    Strategy,
    plan_assembly,
)
from fieldassembly.assembly.planning.kinds import CurlKind, PushKind
from fieldassembly.assembly.problem import ROLES, Role
from fieldassembly.errors import PlanningError
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.profiles import Constant
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials, trial_plan, trial_problem


@dataclass(frozen=True, eq=False)
class SteadyPush(FieldKind):
    """A constant push ``gamma`` along ``angle``, on from ``start`` (the test's new kind)."""

    gamma: float
    angle: float
    start: float
    label: ClassVar[str] = "steady push (test)"
    trial_fields: ClassVar[tuple[str, ...]] = ("gamma",)

    def field(self):
        return Push(float(self.gamma), self.angle, profile=Constant(start=self.start))

    @property
    def parameters(self) -> dict:
        return {"gamma": self.gamma, "angle": self.angle, "start": self.start}

    def perturbed(self, gains):
        return dataclasses.replace(self, gamma=self.gamma * gains.push)

    def translation(self, c0, v0, a, rho, t):
        # the module docstring's closed form, per trial
        a2 = a[:, None]
        c = np.asarray(self.gamma, dtype=float) / rho
        c = c[:, None] if np.ndim(c) else c
        s = np.maximum(t - self.start, 0.0)
        e_t, e_s = np.exp(-a2 * t), np.exp(-a2 * s)
        along = c * (s / a2 - (1.0 - e_s) / (a2 * a2))
        speed = c * (1.0 - e_s) / a2
        n = np.array([math.cos(self.angle), math.sin(self.angle)])
        pos = c0[:, None, :] + v0[:, None, :] * ((1.0 - e_t) / a2)[..., None] + along[..., None] * n
        vel = v0[:, None, :] * e_t[..., None] + speed[..., None] * n
        return pos, vel


class NudgePlanner(StagePlanner):
    """After the rotation, a steady push nudges P1 by a little toward the line, while P2 is held."""

    def plan(self, state: PlanningState) -> None:
        side1, side2 = state.side(Role.INSERTING), state.side(Role.INSERTED)
        toward = 0.0 if side1.sign > 0 else math.pi
        fields = {side1: SteadyPush(0.02, toward, 0.5),
                  side2: RadialKind(state.stiffness[Role.INSERTED], state.origin(Role.INSERTED), hold=True)}
        state.add_stage(state.stage("nudge", "nudge", fields, {"gamma_nudge": 0.02}, "constant from 0.5", 6.0,
                                    state.poses()))


NUDGED = Strategy("paper with a nudge", PAPER_STRATEGY.planners[:3] + (NudgePlanner(),) + PAPER_STRATEGY.planners[3:])


@pytest.fixture(scope="module")
def nudged():
    problem = load_example("rectangle_in_slot").to_problem().with_changes(contact=None)
    return problem, plan_assembly(problem, strategy=NUDGED)


def test_a_new_kind_runs_in_the_exact_engine_as_its_closed_form_says(nudged):
    problem, plan = nudged
    index = [s.name for s in plan.stages].index("nudge")
    result = execute(problem, plan)
    before, after = result.stages[index - 1], result.stages[index]
    kind = plan.stages[index].fields[plan.inserting_side]
    c0 = problem.inserting.centroid_world(before.end_poses[Role.INSERTING])[None]
    v0 = before.end_velocities[Role.INSERTING][None, :2]
    a = np.array([problem.damping / problem.inserting.density])
    want, _ = kind.translation(c0, v0, a, problem.inserting.density, np.array([[6.0]]))
    got = problem.inserting.centroid_world(after.end_poses[Role.INSERTING])
    # the exact engine's integrator tolerance (rtol 1e-11) on a displacement of order 0.1
    np.testing.assert_allclose(got, want[0, 0], atol=1e-8)
    assert abs(got[0] - c0[0, 0]) > 0.01


def test_the_batch_engine_runs_the_new_kind_without_knowing_it(nudged):
    problem, plan = nudged
    spec = MonteCarloSpec(trials=4, seed=9, sensing_error=ErrorModel(1e-4), push_error=ErrorModel(0.02))
    trials = draw_trials(problem, plan, spec, 0, 4)
    batch = run_batch(problem, plan, trials)
    assert not batch.exact.any()        # its closed form carried every trial
    for row in range(4):
        ref = execute(trial_problem(problem, trials, row), trial_plan(plan, problem, trials, row))
        for role in ROLES:
            # the batch engine's tolerance against the exact engine (tests/test_montecarlo.py)
            np.testing.assert_allclose(batch.final_poses[role][row], ref.final_poses[role].as_array(), atol=1e-9)


def test_the_viewer_draws_the_new_kind(nudged):
    problem, plan = nudged
    data = build_viewer_data(problem, plan, execute(problem, plan))
    stage = next(s for s in data["stages"] if s["name"] == "nudge")
    left = stage["fields"][str(plan.inserting_side)]
    assert left["kind"] == "steady push (test)"
    (term,) = left["terms"]
    assert term["b"] == [0.02, 0.0] and term["profile"] == {"kind": "constant", "value": 1.0, "start": 0.5}


def test_an_unknown_kind_is_a_planning_error():
    with pytest.raises(PlanningError, match=r"expected one of .*\bcurl\b.*\bradial\b.*, got 'spiral'"):
        FieldKind.from_parameters("spiral", {})
    with pytest.raises(PlanningError, match="expected a FieldKind, got 'radial'"):
        StagePlan("s", "s", {"left": "radial"}, {}, "constant", 1.0, {}, {})
    with pytest.raises(PlanningError, match="missing parameter 'beta_r'"):
        FieldKind.from_parameters("radial", {"center": [0, 0]})


@pytest.mark.parametrize("name", ["rectangle_in_slot", "asymmetric_pair"])
def test_every_kind_of_a_plan_is_rebuilt_from_its_report(name):
    sc = load_example(name)
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    for stage in plan.stages:
        for side, kind in stage.fields.items():
            again = FieldKind.from_parameters(kind.name, kind.parameters)
            region = stage.line.region(side)
            built, rebuilt = kind.build(region), again.build(region)
            assert again.name == kind.name and again.parameters == kind.parameters
            if built is None:
                assert rebuilt is None
                continue
            for p in ((-4.0, 0.5), (3.0, -1.0), (0.2, 0.1)):
                for t in (0.0, 0.7, 40.0):
                    np.testing.assert_array_equal(built.force_density(p, t), rebuilt.force_density(p, t))


def test_parameters_are_checked_once_at_construction():
    with pytest.raises(PlanningError, match="radial.beta_r: expected a number > 0"):
        RadialKind(-1.0, (0, 0))
    with pytest.raises(PlanningError, match="curl.center: expected a point"):
        CurlKind(1.0, 0.5, 1.0, (0, 0, 0))
    with pytest.raises(PlanningError, match="push.tau"):
        PushKind(1.0, 0.0, 1.0, float("nan"))
    # per-trial values are 1-D arrays, taken row by row
    kind = CurlKind(np.array([1.0, 2.0]), np.array([0.1, 0.2]), 1.0, (0.0, 0.0))
    assert kind.take(1).beta == 2.0 and kind.take(1).turn == 0.2
    assert isinstance(NoField().take(3), NoField)
