"""Running a plan: stage chaining, half-plane violations, overlaps, and the verdict of the judge.

The plans here are built by hand from constant pushes on two centred unit squares, so every
reference is the closed form of the push response, derived by hand: under a force ``gamma`` per
unit area, from rest, with ``a = k / rho`` and ``c = gamma / rho``,

    v(t) = (c / a) (1 - e^{-a t}),    x(t) = (c / a) (t - (1 - e^{-a t}) / a),

and once the field is off a part coasting from ``(x1, v1)`` is at ``x1 + (v1 / a) (1 - e^{-a t})``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
import pytest
from scipy.optimize import brentq

from fieldassembly import Part, Pose
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.judge import FAILURE_CAUSES, assembly_errors, judge
from fieldassembly.assembly.planning import (
    AssemblyPlan,
    FieldKind,
    NoField,
    PartMotion,
    PlannerSettings,
    StagePlan,
    plan_assembly,
)
from fieldassembly.assembly.problem import AssemblyProblem, AssemblySpec, Role, Side, Tolerance, Workspace
from fieldassembly.errors import PlanningError
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.profiles import Constant

SQUARE = Part([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], name="square")  # centroid at its frame's origin
K = 0.5  # damping; the squares have rho = 1, so a = k / rho = 0.5
WS = Workspace(20.0, 10.0)
SLACK = 1e-9 * SQUARE.radius  # the line-depth event's slack (execution.line_depth_event)


def push_from_rest(gamma: float, t):
    """(x, v) of the constant-push response from rest (module docstring)."""
    a, c = K / SQUARE.density, gamma / SQUARE.density
    e = np.exp(-a * np.asarray(t, dtype=float))
    return c / a * (t - (1 - e) / a), c / a * (1 - e)


def coast(x1: float, v1: float, t):
    """(x, v) of a part coasting from (x1, v1) under damping alone (module docstring)."""
    a = K / SQUARE.density
    e = np.exp(-a * np.asarray(t, dtype=float))
    return x1 + v1 / a * (1 - e), v1 * e


def square_problem(inserting: Pose, inserted: Pose = Pose(8.0, 0.0, 0.0), **kw) -> AssemblyProblem:
    # assembled: P2 at the right origin (5, 0), P1 flush against its left side at (4, 0)
    return AssemblyProblem(SQUARE, SQUARE, K, WS, inserting, inserted, AssemblySpec(0.0, Pose(-1.0, 0.0, 0.0)), **kw)


@dataclass(frozen=True, eq=False)
class ConstantPush(FieldKind):
    """A constant push ``gamma`` along +x (no fade-out): the test's own field kind, for the exact engine."""

    gamma: float
    label: ClassVar[str] = "constant push (test)"

    def field(self):
        return Push(self.gamma, 0.0, profile=Constant())

    @property
    def parameters(self) -> dict:
        return {"gamma": self.gamma, "angle": 0.0}


def stage(name: str, duration: float, gamma: float | None = None, crossing_after: float | None = None,
          sides=(Side.LEFT, Side.RIGHT)) -> StagePlan:
    """A stage with a constant push of ``gamma`` along +x in the left half plane (None: no field anywhere);
    P1 and P2 in the half planes ``sides``, P1 allowed over the line after ``crossing_after``."""
    left = NoField() if gamma is None else ConstantPush(gamma)
    parts = {Role.INSERTING: PartMotion(sides[0], crossing_after), Role.INSERTED: PartMotion(sides[1])}
    return StagePlan(name, "test", {Side.LEFT: left, Side.RIGHT: NoField()}, {}, "constant", duration, {}, parts)


def hand_plan(problem: AssemblyProblem, *stages: StagePlan, inserting_side: Side = Side.LEFT) -> AssemblyPlan:
    return AssemblyPlan(stages=tuple(stages), feasible=True, reason=None, checks=(), inserting_side=inserting_side,
                        symmetric=True, targets=problem.target_poses(), damping=K, settings=PlannerSettings())


# ----------------------------------------------------------------------------------------------
# Stages chain poses and velocities
# ----------------------------------------------------------------------------------------------


def test_stages_hand_over_pose_and_velocity():
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    result = execute(problem, hand_plan(problem, stage("push", 4.0, gamma=0.3), stage("coast", 6.0)))
    x1, v1 = push_from_rest(0.3, 4.0)
    x2, v2 = coast(-6.0 + x1, v1, 6.0)
    first, second = result.stages
    assert first.end_poses["inserting"].x == pytest.approx(-6.0 + x1, abs=1e-9)
    assert first.end_velocities["inserting"] == pytest.approx([v1, 0.0, 0.0], abs=1e-9)
    # the coast starts where the push left the part, moving: were the velocity dropped, it would stay put
    np.testing.assert_array_equal(second.trajectory.trajectories[0].states[0],
                                  [first.end_poses["inserting"].x, 0.0, 0.0, *first.end_velocities["inserting"]])
    assert second.end_poses["inserting"].x == pytest.approx(x2, abs=1e-9)
    assert second.end_velocities["inserting"] == pytest.approx([v2, 0.0, 0.0], abs=1e-9)
    assert result.final_poses["inserting"].x == pytest.approx(x2, abs=1e-9)
    # P2 feels no field and stays where it started
    assert result.final_poses["inserted"].as_array() == pytest.approx([8.0, 0.0, 0.0], abs=1e-12)
    assert not result.violations and result.overlap is None


def test_execution_starts_from_given_initial_poses_and_reports_progress():
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    seen = []
    result = execute(problem, hand_plan(problem, stage("push", 4.0, gamma=0.3), stage("coast", 6.0)),
                     initial_poses={"inserting": Pose(-7.0, 1.0, 0.2), "inserted": Pose(6.0, -1.0, 0.0)},
                     progress=lambda i, name: seen.append((i, name)))
    assert seen == [(0, "push"), (1, "coast")]
    x1, v1 = push_from_rest(0.3, 4.0)
    x2, _ = coast(-7.0 + x1, v1, 6.0)
    # a uniform push on a part wholly in its half plane exerts no torque: it slides at its angle
    assert result.final_poses["inserting"].as_array() == pytest.approx([x2, 1.0, 0.2], abs=1e-9)


# ----------------------------------------------------------------------------------------------
# Half-plane violations and the allowance after crossing_after
# ----------------------------------------------------------------------------------------------


def crossing_time(gamma: float, gap: float) -> float:
    """When the leading edge, ``gap`` from the line at rest, is ``SLACK`` over it (the event's root)."""
    return brentq(lambda t: float(push_from_rest(gamma, t)[0]) - gap - SLACK, 0.0, 50.0, xtol=1e-15, rtol=1e-15)


def test_a_half_plane_violation_is_located_by_the_integrators_event():
    # the leading edge of P1 at x = -3 starts 2.5 from the dividing line
    problem = square_problem(Pose(-3.0, 0.0, 0.0))
    result = execute(problem, hand_plan(problem, stage("push", 10.0, gamma=0.5)))
    t_cross = crossing_time(0.5, 2.5)
    assert len(result.violations) == 1
    violation = result.violations[0]
    assert (violation.stage, violation.part) == ("push", "inserting")
    assert violation.first_time == pytest.approx(t_cross, abs=1e-9)
    # the push weakens as the part leaves its half plane, so it goes less deep than an unconfined push would
    assert 0.0 < violation.depth <= float(push_from_rest(0.5, 10.0)[0]) - 2.5
    assert any("over the dividing line in stage 'push' from t = " in w for w in result.warnings)
    # a violation that ends far from the assembly is judged by its first cause
    assert not result.success and result.failure == "half-plane violation"


def test_a_crossing_after_the_stage_allowance_is_no_violation():
    problem = square_problem(Pose(-3.0, 0.0, 0.0))
    t_cross = crossing_time(0.5, 2.5)
    allowed = execute(problem, hand_plan(problem, stage("push", 10.0, gamma=0.5, crossing_after=0.9 * t_cross)))
    assert not allowed.violations
    assert not any("dividing line" in w for w in allowed.warnings)
    # an allowance that starts after the crossing: the part was over the line too early
    early = execute(problem, hand_plan(problem, stage("push", 10.0, gamma=0.5, crossing_after=1.1 * t_cross)))
    assert len(early.violations) == 1
    assert early.violations[0].first_time == pytest.approx(t_cross, abs=1e-9)
    # only the depths recorded before the allowance count
    assert 0.0 < early.violations[0].depth <= float(push_from_rest(0.5, 1.1 * t_cross)[0]) - 2.5


def test_the_inserted_part_may_never_cross():
    # crossing_after allows P1 only: P2 pushed over the line from the left is a violation anyway
    problem = AssemblyProblem(SQUARE, SQUARE, K, WS, Pose(6.0, 3.0, 0.0), Pose(-3.0, -2.0, 0.0),
                              AssemblySpec(0.0, Pose(1.0, 0.0, 0.0)))
    plan = hand_plan(problem, stage("push", 10.0, gamma=0.5, crossing_after=0.0, sides=(Side.RIGHT, Side.LEFT)),
                     inserting_side=Side.RIGHT)
    result = execute(problem, plan)
    assert [(v.part, v.stage) for v in result.violations] == [("inserted", "push")]
    assert result.violations[0].first_time == pytest.approx(crossing_time(0.5, 2.5), abs=1e-9)


# ----------------------------------------------------------------------------------------------
# The first overlap
# ----------------------------------------------------------------------------------------------


def test_the_first_overlap_is_timed_on_the_stage_clock():
    # P1 is pushed for 1 time unit, then coasts over the line (allowed) into P2, whose left side is at x = 1
    problem = square_problem(Pose(-1.5, 0.0, 0.0), inserted=Pose(1.5, 0.0, 0.0))
    plan = hand_plan(problem, stage("push", 1.0, gamma=2.0), stage("coast", 10.0, crossing_after=0.0))
    result = execute(problem, plan)
    x1, v1 = push_from_rest(2.0, 1.0)
    lead = -1.0 + x1  # P1's leading edge when the coast starts
    # overlap counts once its area (depth times the unit height) exceeds tolerance.overlap of a square
    depth = problem.tolerance.overlap * SQUARE.area
    a = K / SQUARE.density
    t_overlap = -math.log(1 - a * (1.0 + depth - lead) / v1) / a
    assert lead < 0 and not result.violations
    assert result.overlap is not None and result.overlap.stage == "coast"
    # bisected to 1e-9 time units (dynamics.OverlapReport)
    assert result.overlap.time == pytest.approx(t_overlap, abs=2e-9)
    assert result.overlap.max_area > depth
    assert not result.success and result.failure == "overlap"
    assert result.to_dict()["overlap"] == {"stage": "coast", "time": result.overlap.time,
                                           "max_area": result.overlap.max_area}


# ----------------------------------------------------------------------------------------------
# The verdict
# ----------------------------------------------------------------------------------------------


def test_assembly_errors_by_hand():
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    # P2 turned by 0.1 at (5.2, -0.1); P1 where the assembly puts it relative to that pose, then moved
    p2 = Pose(5.2, -0.1, 0.1)
    c, s = math.cos(0.1), math.sin(0.1)
    seated = Pose(5.2 - c, -0.1 - s, 0.1)  # P1's frame at (-1, 0) in P2's frame
    errors = assembly_errors(problem, {"inserting": Pose(seated.x + 0.003, seated.y - 0.004, 0.1 + 0.02),
                                       "inserted": p2})
    assert errors.position == pytest.approx(0.005, rel=1e-12)  # hypot(0.003, 0.004), the frame is turned alike
    assert errors.orientation == pytest.approx(0.02, rel=1e-12)
    assert errors.inserted_position == pytest.approx(math.hypot(0.2, 0.1), rel=1e-12)  # from (5, 0)
    assert errors.inserted_orientation == pytest.approx(0.1, rel=1e-12)


def test_the_judge_names_the_first_cause_in_order():
    problem = square_problem(Pose(-6.0, 0.0, 0.0), tolerance=Tolerance(position=1e-3, orientation=2e-3))
    cases = [  # violated, overlapped, position, orientation -> success, failure
        (False, False, 1e-3, 2e-3, True, None),  # on the tolerance is within it
        (True, False, 0.0, 0.0, True, None),  # a violation alone is a warning
        (False, False, 1.1e-3, 0.0, False, "position error"),
        (False, False, 0.0, 2.1e-3, False, "orientation error"),
        (False, True, 0.0, 0.0, False, "overlap"),
        (True, True, 1.0, 1.0, False, "half-plane violation"),
        (False, False, 1.0, 1.0, False, "position error"),
    ]
    for violated, overlapped, position, orientation, success, failure in cases:
        verdict = judge(problem, violated, overlapped, position, orientation)
        assert (bool(verdict.success), verdict.failure) == (success, failure)
    # and the same cases at once, as arrays
    columns = list(zip(*cases))
    batch = judge(problem, *(np.array(col) for col in columns[:4]))
    assert batch.success.tolist() == list(columns[4])
    assert batch.failures() == list(columns[5])
    # the causes of the paper's model, in the order the verdict tests them
    paper = ["half-plane violation", "overlap", "position error", "orientation error"]
    assert [c for c in FAILURE_CAUSES if c in paper] == paper


def test_the_execution_verdict_follows_the_closed_form_end_pose():
    # P1 at x = -6 gets a short push, then coasts over the line (allowed) towards its assembly pose
    # at x = 6.9, 0.1 short of P2 at (8, 0) (so that a turned P1 does not overlap it). A push on a
    # part wholly in its half plane has no torque, so P1 keeps its start angle. Reference: the closed
    # forms of the module docstring; a push of gamma for T1 moves a part gamma T1 / k in all once it
    # has coasted to rest (the impulse over the damping), so gamma = 12.9 k / T1 brings it home. With
    # a = k / rho = 0.5 and T1 = 1, P1's leading edge ends the push at -5.5 + x1 = -2.75: it crosses
    # the line only while coasting.
    # P2 rests at (8, 0), 3 from the centre of its half plane: its placement is not what this test judges
    tol = Tolerance(position=1e-3, orientation=2e-3, placement=10.0)
    gamma = 12.9 * K / 1.0
    x1, v1 = push_from_rest(gamma, 1.0)
    assert -5.5 + x1 < 0.0

    def run(coast_time: float, theta: float = 0.0):
        problem = AssemblyProblem(SQUARE, SQUARE, K, WS, Pose(-6.0, 0.0, theta), Pose(8.0, 0.0, 0.0),
                                  AssemblySpec(0.0, Pose(-1.1, 0.0, 0.0)), tolerance=tol)
        plan = hand_plan(problem, stage("push", 1.0, gamma=gamma), stage("coast", coast_time, crossing_after=0.0))
        x_end = float(coast(-6.0 + x1, v1, coast_time)[0])
        return execute(problem, plan), 6.9 - x_end  # the position error by hand: short of x = 6.9

    # coasting 40: short by (v1 / a) e^{-20} = 4 gamma (1 - e^{-1/2}) e^{-20} = 2.1e-8, inside the tolerance
    result, short = run(40.0)
    assert short == pytest.approx(4.0 * gamma * (1 - math.exp(-0.5)) * math.exp(-20.0), abs=1e-13)
    assert (result.success, result.failure) == (True, None)
    assert result.errors.position == pytest.approx(short, abs=1e-9)
    # coasting 8: short by (v1 / a) e^{-4} = 0.19, far outside the tolerance
    result, short = run(8.0)
    assert short > 100 * tol.position
    assert (result.success, result.failure) == (False, "position error")
    assert result.errors.position == pytest.approx(short, abs=1e-9)
    # home, but turned by 0.003 > 2e-3 from the start: the orientation error is the start angle
    result, short = run(40.0, theta=0.003)
    assert result.errors.orientation == pytest.approx(0.003, abs=1e-12)
    assert result.errors.position == pytest.approx(short, abs=1e-9)  # the square's frame is its centroid
    assert result.overlap is None and not result.violations
    assert (result.success, result.failure) == (False, "orientation error")
    # short and turned: the position error is named first (the judge's order, pinned above)
    result, _ = run(8.0, theta=0.003)
    assert (result.success, result.failure) == (False, "position error")


def test_a_violation_that_still_assembles_is_a_warning():
    # the paper's plan for two squares, with the final push's allowance removed: P1 crosses the line
    # coasting, after its push is off, as planned, but the execution now counts that as a violation
    problem = AssemblyProblem(SQUARE, SQUARE, 0.3, WS, Pose(-6.0, 1.0, 0.3), Pose(6.0, -1.0, 0.0),
                              AssemblySpec(0.0, Pose(-1.0, 0.0, 0.0)))
    plan = plan_assembly(problem)
    assert plan.feasible and plan.symmetric
    final = plan.final_push
    no_allowance = {**final.parts, Role.INSERTING: replace(final.parts[Role.INSERTING], crossing_after=None)}
    stages = tuple(s if s is not final else replace(s, parts=no_allowance) for s in plan.stages)
    result = execute(problem, replace(plan, stages=stages))
    assert result.success and result.failure is None
    assert [v.part for v in result.violations] == ["inserting"]
    assert result.violations[0].first_time >= final.crossing_after  # after the push is off (active-phase check)
    assert "a part crossed the dividing line but the assembly still succeeded" in result.warnings
    # with the allowance in place the same run has no violation
    assert not execute(problem, plan).violations


def test_execute_refuses_its_arguments_in_the_wrong_order():
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    plan = hand_plan(problem, stage("coast", 1.0))
    with pytest.raises(PlanningError, match=r"expected \(problem, plan, settings\) in that order"):
        execute(plan, problem)


def test_result_dict_lists_every_stage():
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    result = execute(problem, hand_plan(problem, stage("push", 4.0, gamma=0.3), stage("coast", 6.0)))
    d = result.to_dict()
    assert {"success", "failure", "errors", "overlap", "half_plane_violations", "warnings", "stages"} <= set(d)
    assert [s["name"] for s in d["stages"]] == ["push", "coast"]
    assert [s["duration"] for s in d["stages"]] == [4.0, 6.0]
    assert d["stages"][0]["end_velocities"]["inserting"] == pytest.approx(list(result.stages[0].end_velocities[
        "inserting"]))
    assert all(s["steps"] == len(r.trajectory.times) for s, r in zip(d["stages"], result.stages))


def test_the_judge_fails_deep_penetration_and_names_stuck_contacts():
    from fieldassembly.assembly.judge import CONTACT, OPPOSING_CONTACT
    from fieldassembly.physics.contact.settings import ContactSettings

    p = square_problem(Pose(-6.0, 0.0, 0.0), contact=ContactSettings())
    slop = min(1e-4 * SQUARE.radius, 0.1 * p.tolerance.position)  # judge.contact_slop, by hand
    ok = judge(p, False, False, 0.0, 0.0, penetration=1.1 * slop * 0.999, contact=CONTACT)
    deep = judge(p, False, False, 0.0, 0.0, penetration=1.1 * slop * 1.001, contact=CONTACT)
    assert bool(ok.success) and ok.pair_state == "seated"
    assert not bool(deep.success) and deep.failures() == ["penetration"]
    assert judge(p, False, False, 2e-3, 0.0, contact=OPPOSING_CONTACT).failures() == ["wedged"]
    assert judge(p, False, False, 2e-3, 0.0, contact=CONTACT).failures() == ["jammed"]
    # without a contact model a penetration is never measured, so it cannot fail a run
    assert bool(judge(square_problem(Pose(-6.0, 0.0, 0.0)), False, False, 0, 0, penetration=1.0).success)


def test_an_assembly_in_the_wrong_place_fails_with_cause_placement():
    # P1 at its relative pose to P2, but P2 0.05 from its target: assembled, misplaced (tolerance.placement,
    # ten position tolerances by default); a P2 0.005 off is within it
    problem = square_problem(Pose(-6.0, 0.0, 0.0))
    assert problem.tolerance.placement == pytest.approx(10 * problem.tolerance.position)
    target2 = problem.target_poses()[Role.INSERTED]
    plan = hand_plan(problem, stage("rest", 1.0, crossing_after=0.0))
    for shift, failure in ((0.05, "placement"), (0.005, None)):
        p2 = Pose(target2.x, target2.y + shift, target2.theta)
        p1 = problem.assembly.inserting_target(p2)
        result = execute(problem, plan, initial_poses={Role.INSERTING: p1, Role.INSERTED: p2})
        assert result.errors.position < 1e-12 and result.errors.inserted_position == pytest.approx(shift, rel=1e-9)
        assert result.failure == failure
    # the one judge, on arrays: the placement error is the last cause tested
    verdict = judge(problem, np.array([False, False]), np.array([False, False]), np.zeros(2), np.zeros(2),
                    placement_error=np.array([0.5, 1e-3]))
    assert verdict.failures() == ["placement", None]
    assert "placement" == FAILURE_CAUSES[-1]
