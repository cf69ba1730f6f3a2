"""The planner's stages, parameters and checks, and the execution of its plans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fieldassembly import Part, Pose
from fieldassembly import closed_form as cf
from fieldassembly.execution import execute
from fieldassembly.geometry import wrap_angle
from fieldassembly.planning import PlannerSettings, plan_assembly
from fieldassembly.problem import AssemblyProblem, AssemblySpec, Tolerance, Workspace, allowed_centroids
from fieldassembly.scenario import list_examples, load_example
from fieldassembly.shapes import make_shape


@pytest.mark.parametrize("name", sorted(list_examples()))
def test_every_example_plans_executes_and_succeeds(name):
    sc = load_example(name)
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    assert plan.feasible, plan.reason
    result = execute(problem, plan)
    assert result.success, (result.failure, result.errors, result.warnings)
    assert result.errors.position <= problem.tolerance.position
    assert result.errors.orientation <= problem.tolerance.orientation
    assert result.overlap is None and not result.violations


def test_plan_parameters_are_the_closed_form_inverses():
    sc = load_example("asymmetric_pair")
    problem = sc.to_problem()
    plan = plan_assembly(problem)
    k = problem.damping
    m = plan.magnitudes
    turn1 = wrap_angle(problem.target_poses()["inserting"].theta - problem.sensed_theta("inserting"))
    assert m["beta_1"] == cf.curl_beta_for_angle(turn1, k)  # inverse of eq. (15)
    targets = problem.target_poses()
    c_goal = problem.inserting.centroid_world(targets["inserting"])
    origin = problem.workspace.origin("left")
    assert m["gamma_y"] == pytest.approx(cf.push_gamma_for_distance(abs(c_goal[1] - origin[1]), k), rel=1e-14)
    assert m["gamma_x"] == pytest.approx(cf.push_gamma_for_distance(abs(c_goal[0] - origin[0]), k), rel=1e-14)


def square_problem(sensed_inserting: float, assembly_theta: float, damping: float = 0.3) -> AssemblyProblem:
    square = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    return AssemblyProblem(square, square, damping, Workspace(20, 10), Pose(-5, 1, sensed_inserting),
                           Pose(5, 0, 0.0), AssemblySpec(0.0, Pose(-1.0, 0.0, assembly_theta)))


def test_paper_numbers_give_beta_1_651163():
    # paper section 3.2: k = 0.3 and a turn of pi need beta = 0.6 pi / (pi - 2) = 1.651163
    plan = plan_assembly(square_problem(0.0, math.pi))
    assert plan.magnitudes["beta_1"] == pytest.approx(1.651163, abs=5e-7)
    assert plan.magnitudes["beta_2"] == 0.0


def test_rotation_uses_the_shortest_signed_turn_from_the_sensed_angle():
    # from -3 rad to +3 rad the short way is 6 - 2 pi (about -0.28), not +6
    plan = plan_assembly(square_problem(-3.0, 3.0))
    beta = plan.magnitudes["beta_1"]
    assert cf.rotation_angle(beta, 0.3) == pytest.approx(6.0 - 2 * math.pi, rel=1e-12)
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)


def test_symmetric_pair_gets_one_push_and_asymmetric_two():
    sym = plan_assembly(load_example("rectangle_pair").to_problem())
    asym = plan_assembly(load_example("asymmetric_pair").to_problem())
    assert sym.symmetric and sym.pushes == 1
    assert [s.name for s in sym.stages] == ["centering", "rotation", "horizontal push"]
    assert not asym.symmetric and asym.pushes == 2
    assert [s.name for s in asym.stages] == ["centering", "rotation", "vertical push", "horizontal push"]


def test_inserting_part_may_be_in_the_right_half_plane():
    sc = load_example("rectangle_in_slot")
    base = sc.to_problem()
    # mirror the task: P2 turned by pi so its slot faces +x... and P1 on the right, coming from +x
    problem = base.with_changes(
        inserting_pose=Pose(6.5, 2.0, 0.9), inserted_pose=Pose(-5.0, -1.0, 2.5),
        assembly=AssemblySpec(math.pi, Pose(-2.0, 1.0, 0.0)))
    plan = plan_assembly(problem)
    assert plan.inserting_side == "right" and plan.feasible, plan.reason
    push = plan.stage("horizontal push").fields["right"].parameters
    assert push["angle"] == math.pi
    assert execute(problem, plan).success


def close_to_line_problem() -> AssemblyProblem:
    """k/rho = 1 and a narrow workspace: the inserting part's leading edge is 1.5 from the line."""
    bar = Part([[0, 0], [3, 0], [3, 1], [0, 1]], density=1.0)
    block = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
    return AssemblyProblem(bar, block, 1.0, Workspace(12.0, 8.0), Pose(-3.0, -0.5, 0.2), Pose(3.5, -1.0, 0.3),
                           AssemblySpec(0.0, Pose(-2.0, 1.0, 0.0)))


def test_active_phase_condition_is_detected_and_repaired():
    problem = close_to_line_problem()
    # NOTES.md: at k/rho = 1, d1/d = 0.670 with tau = 1
    assert cf.active_phase_fraction(1.0, 1.0) == pytest.approx(0.670, abs=1e-3)
    unadjusted = plan_assembly(problem, PlannerSettings(adjust=False))
    check = next(c for c in unadjusted.checks if c.name == "active push phase")
    assert not check.passed and not unadjusted.feasible
    assert "active push phase" in unadjusted.reason
    adjusted = plan_assembly(problem)
    check = next(c for c in adjusted.checks if c.name == "active push phase")
    assert check.passed and check.adjusted and adjusted.feasible
    tau = adjusted.stage("horizontal push").fields["left"].parameters["tau"]
    assert tau < 1.0
    assert adjusted.magnitudes["gamma_x"] == pytest.approx(
        cf.push_gamma_for_distance(unadjusted.stage("horizontal push").fields["left"].parameters["distance"],
                                   1.0, cf.FadeOut(tau=tau)), rel=1e-14)
    good = execute(problem, adjusted)
    assert good.success, good.failure
    # the check is not cosmetic: the unadjusted plan straddles the line while pushed and falls short
    bad = execute(problem, unadjusted)
    assert not bad.success
    assert any(v.part == "inserting" and v.stage == "horizontal push" for v in bad.violations)
    assert bad.errors.position > problem.tolerance.position  # it falls short of the assembly pose


def overshoot_problem() -> AssemblyProblem:
    """An L whose centroid sits far off its bounding-box centre, in a tight workspace."""
    l_part = make_shape("L", width=3.0, height=3.0, thickness=0.6)
    block = make_shape("rectangle", width=1.0, height=1.0)
    return AssemblyProblem(l_part, block, 0.2, Workspace(14.0, 7.0), Pose(-6.6, -3.4, 0.0), Pose(3.5, 0.0, 0.0),
                           AssemblySpec(0.0, Pose(-3.2, 0.0, 0.0)))


def test_centering_overshoot_is_repaired_by_lowering_the_radial_stiffness():
    problem = overshoot_problem()
    unadjusted = plan_assembly(problem, PlannerSettings(adjust=False))
    check = next(c for c in unadjusted.checks if c.name == "centering overshoot (inserting)")
    assert not check.passed
    adjusted = plan_assembly(problem)
    check = next(c for c in adjusted.checks if c.name == "centering overshoot (inserting)")
    assert check.passed and check.adjusted
    beta_r = adjusted.magnitudes["beta_r1"]
    assert beta_r < 1.0
    # start the part at the worst allowed corner and run only the centering stage of each plan
    part, side = problem.inserting, "left"
    xmin, xmax, ymin, ymax = allowed_centroids(part, 0.0, problem.workspace.half_bounds(side))
    worst = problem.with_changes(inserting_pose=part.pose_from_centroid((xmin, ymin), 0.0))
    for plan, should_violate in ((unadjusted, True), (adjusted, False)):
        one_stage = plan.__class__(**{**plan.__dict__, "stages": plan.stages[:1]})
        result = execute(worst, one_stage)
        violated = any(v.part == "inserting" for v in result.violations)
        assert violated == should_violate


def test_blocked_approach_path_fails_with_a_reason():
    # a flared (locking) dovetail cannot be slid into its socket by a planar push
    tail = make_shape("dovetail", width=2, height=3, tail_length=1.5, tail_root=1.0, tail_tip=1.6)
    socket = make_shape("dovetail_socket", width=4, height=3, depth=1.5, mouth=1.1, bottom=1.7)
    problem = AssemblyProblem(tail, socket, 0.3, Workspace(20, 10), Pose(-6, 0, 0.2), Pose(4, 0, 0.0),
                              AssemblySpec(0.0, Pose(-2.0, 0.0, 0.0)))
    plan = plan_assembly(problem)
    assert not plan.feasible
    assert "approach path" in plan.reason
    assert not next(c for c in plan.checks if c.name == "approach path").passed


def test_targets_outside_the_workspace_fail_with_a_reason():
    square = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    problem = AssemblyProblem(square, square, 0.3, Workspace(20, 10), Pose(-5, 0, 0), Pose(5, 0, 0),
                              AssemblySpec(0.0, Pose(-1.0, 4.7, 0.0)))
    plan = plan_assembly(problem)
    assert not plan.feasible and "workspace" in plan.reason


def test_stage_durations_come_from_closed_form_settle_times():
    sc = load_example("rectangle_pair")
    problem = sc.to_problem()
    plan = plan_assembly(problem)
    tol = plan.settings.settle_fraction * problem.tolerance.orientation
    rot = plan.stage("rotation")
    for key, role in (("beta_1", "inserting"), ("beta_2", "inserted")):
        beta = rot.magnitudes[key]
        remaining = beta * (math.pi - 2) / (2 * 0.3) - float(
            cf.first_order_response(beta, rot.duration, problem.part(role).density, 0.3).displacement)
        assert abs(remaining) <= tol * (1 + 1e-9)
    assert plan.total_duration == pytest.approx(sum(s.duration for s in plan.stages))


def test_plan_table_and_dict():
    plan = plan_assembly(load_example("asymmetric_pair").to_problem())
    text = plan.table()
    for words in ("centering", "rotation", "vertical push", "horizontal push", "beta_1=", "gamma_x=", "feasible"):
        assert words in text
    d = plan.to_dict()
    assert d["pushes"] == 2 and len(d["stages"]) == 4
    assert set(d["magnitudes"]) == {"beta_r1", "beta_r2", "beta_1", "beta_2", "gamma_y", "gamma_x"}


def test_execution_reports_overlap():
    # a push far longer than planned drives P1 into P2
    sc = load_example("rectangle_pair")
    problem = sc.to_problem()
    plan = plan_assembly(problem)
    push = plan.stage("horizontal push")
    field = push.fields["left"]
    stronger = field.field.__class__(**{**field.field.__dict__, "gamma": field.field.gamma * 1.2})
    stages = plan.stages[:-1] + (push.__class__(**{**push.__dict__, "fields": {
        "left": field.__class__(field.kind, stronger, field.parameters), "right": push.fields["right"]}}),)
    result = execute(problem, plan.__class__(**{**plan.__dict__, "stages": stages}))
    assert not result.success and result.failure == "overlap"
    assert result.overlap.stage == "horizontal push" and result.overlap.max_area > 0


def test_tolerance_validation():
    with pytest.raises(Exception, match="tolerance.position: expected a finite number > 0"):
        Tolerance(position=0.0)
    assert np.isfinite(Tolerance().overlap)
