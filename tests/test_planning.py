"""The planner's stages, parameters and checks, each checked against the paper's laws or a simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fieldassembly import Part, Pose, simulate
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import PlannerSettings, plan_assembly
from fieldassembly.assembly.problem import AssemblyProblem, AssemblySpec, Tolerance, Workspace, allowed_centroids
from fieldassembly.geometry.pose import wrap_angle
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.io.scenario import DEFAULT_EXAMPLE, list_examples, load_example
from fieldassembly.physics import closed_form as cf


@pytest.mark.parametrize("name", [  # the default example in make check; the flush ones (with contact) in make test
    n if n == DEFAULT_EXAMPLE else pytest.param(n, marks=pytest.mark.slow) for n in sorted(list_examples())])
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


PAPER_G = math.pi / 2 - 1
"""Integral of the paper's profile 1 - sin t on [0, pi/2] (docs/notes.md: G = tau (pi/2 - 1), tau = 1)."""


def paper_model(name: str) -> tuple[AssemblyProblem, PlannerSettings]:
    """A built-in example in the paper's model: no contact between the parts (the pushes are eq. 17's)."""
    sc = load_example(name)
    return sc.to_problem().with_changes(contact=None), sc.planner_settings()


def test_plan_magnitudes_follow_eqs_15_and_17_written_out():
    problem, settings = paper_model("asymmetric_pair")
    plan = plan_assembly(problem, settings)
    k = problem.damping
    m = plan.magnitudes
    # the assembly angles: P2 at inserted_theta, P1 at inserted_theta + the relative angle (docs/scenario.md)
    spec = problem.assembly
    turn1 = math.remainder(spec.inserted_theta + spec.relative_pose.theta - problem.sensed_theta("inserting"),
                           2 * math.pi)
    turn2 = math.remainder(spec.inserted_theta - problem.sensed_theta("inserted"), 2 * math.pi)
    # eq. 15: theta = beta (pi - 2) / (2 k), so beta = theta k / G
    assert m["beta_1"] == pytest.approx(turn1 * k / PAPER_G, rel=1e-14)
    assert m["beta_2"] == pytest.approx(turn2 * k / PAPER_G, rel=1e-14)
    # eq. 17: gamma = d k / G for the vertical then the horizontal leg from the left origin to the goal
    c_goal = problem.inserting.centroid_world(problem.target_poses()["inserting"])
    origin = (-problem.workspace.width / 4, 0.0)  # docs/scenario.md: the half planes' origins are (±width/4, 0)
    assert m["gamma_y"] == pytest.approx(abs(c_goal[1] - origin[1]) * k / PAPER_G, rel=1e-14)
    assert m["gamma_x"] == pytest.approx(abs(c_goal[0] - origin[0]) * k / PAPER_G, rel=1e-14)


def worst_start(problem: AssemblyProblem, role) -> Pose:
    """The allowed start farthest from the half plane's origin, at the sensed angle (the centering's design case)."""
    part, side, theta = problem.part(role), problem.side_of(role), problem.sensed_theta(role)
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, problem.workspace.half_bounds(side))
    origin = problem.workspace.origin(side)
    corner = max(((x, y) for x in (xmin, xmax) for y in (ymin, ymax)),
                 key=lambda c: math.hypot(c[0] - origin[0], c[1] - origin[1]))
    return part.pose_from_centroid(corner, theta)


@pytest.mark.parametrize("name", ["asymmetric_pair", "rectangle_pair"])
def test_each_simulated_stage_ends_at_its_planned_pose_within_the_settle_fraction(name):
    """Every stage, simulated alone from its planned start, leaves exactly the settle residual.

    A stage lasts until its closed-form residual falls to ``settle_fraction`` of the tolerance, so the
    simulated residual is at most that, and for the part that sets the duration it is that (to the
    integrator's 1e-11). A wrong magnitude (eqs. 15, 17) misses the planned pose by far more; a wrong
    settle time leaves a residual off by a factor e^{a dt}. The centering stage starts from the
    allowed corner farthest from the origin, the case its duration is designed for.
    """
    problem, settings = paper_model(name)
    plan = plan_assembly(problem, settings)
    tol = {"position": settings.settle_fraction * problem.tolerance.position,
           "orientation": settings.settle_fraction * problem.tolerance.orientation}
    for i, stage in enumerate(plan.stages):
        what = "orientation" if stage.kind == "rotation" else "position"
        residuals = []
        for role in ("inserting", "inserted"):
            part = problem.part(role)
            start = worst_start(problem, role) if i == 0 else plan.stages[i - 1].predicted_end[role]
            traj = simulate(part, stage.world_field(), start, problem.damping, stage.duration)
            planned = stage.predicted_end[role]
            if what == "orientation":
                turn = planned.theta - start.theta
                left = planned.theta - traj.final_pose.theta
                # a first-order response from rest moves one way: what is left lies in the turning sense
                assert left * turn >= 0 or turn == 0, (stage.name, role)
                residuals.append(abs(left))
            else:
                residuals.append(float(np.hypot(*(traj.centroids[-1] - part.centroid_world(planned)))))
        assert max(residuals) <= tol[what] * (1 + 1e-6), (stage.name, residuals)
        assert max(residuals) >= tol[what] * (1 - 1e-6), (stage.name, residuals)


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
    problem = square_problem(-3.0, 3.0)
    plan = plan_assembly(problem)
    beta = plan.magnitudes["beta_1"]
    # eq. 15: theta = beta (pi - 2) / (2 k)
    assert beta * (math.pi - 2) / (2 * 0.3) == pytest.approx(6.0 - 2 * math.pi, rel=1e-12)
    # and the simulated stage lands on +3 rad the short way, to the settle residual
    rot = plan.stage("rotation")
    start = plan.stages[0].predicted_end["inserting"]
    traj = simulate(problem.inserting, rot.world_field(), start, 0.3, rot.duration)
    assert traj.final_pose.theta - start.theta == pytest.approx(6.0 - 2 * math.pi,
                                                                abs=plan.settings.settle_fraction * 1e-3 * (1 + 1e-6))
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
    # docs/notes.md: at k/rho = 1, d1/d = 0.670 with tau = 1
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
    # the part starts at the left origin (-3, 0) and its goal centroid is 1.5 to the right of P2's origin (3, 0)
    distance = unadjusted.stage("horizontal push").fields["left"].parameters["distance"]
    goal = problem.inserting.centroid_world(problem.target_poses()["inserting"])
    assert distance == pytest.approx(goal[0] + 3.0, rel=1e-14)
    # eq. 17 with docs/notes.md's G = tau (pi/2 - 1): gamma = d k / (tau (pi/2 - 1)), k = 1
    assert adjusted.magnitudes["gamma_x"] == pytest.approx(distance * 1.0 / (tau * PAPER_G), rel=1e-14)
    good = execute(problem, adjusted)
    assert good.success, good.failure
    # the repaired push keeps the part wholly in its half plane while it is on
    assert not good.violations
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
    # the repair lowers beta_r just enough (brentq, then 1e-6 below the root): with docs/notes.md's overshoot
    # x0 exp(-k pi / (2 rho lam)), lam = sqrt(4 rho beta_r - k^2) / (2 rho), the reflected worst start of the
    # allowed box lands inside it at beta_r and outside it 1e-4 above
    part, side = problem.inserting, "left"
    xmin, xmax, ymin, ymax = allowed_centroids(part, 0.0, problem.workspace.half_bounds(side))
    origin = np.array([-problem.workspace.width / 4, 0.0])

    def excess(stiffness: float) -> float:
        lam = math.sqrt(4 * part.density * stiffness - 0.2 ** 2) / (2 * part.density)
        ratio = math.exp(-0.2 * math.pi / (2 * part.density * lam))
        worst = -math.inf
        for cx in (xmin, xmax):
            for cy in (ymin, ymax):
                q = origin - ratio * (np.array([cx, cy]) - origin)
                worst = max(worst, xmin - q[0], q[0] - xmax, ymin - q[1], q[1] - ymax)
        return worst

    assert excess(1.0) > 0 and excess(beta_r) <= 0 < excess(beta_r * (1 + 1e-4))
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


def test_plan_table_and_dict():
    plan = plan_assembly(load_example("asymmetric_pair").to_problem())
    text = plan.table()
    for words in ("centering", "rotation", "vertical push", "horizontal push", "beta_1=", "gamma_x=", "feasible"):
        assert words in text
    d = plan.to_dict()
    assert d["pushes"] == 2 and len(d["stages"]) == 4
    # the example's flush seat with the default contact model adds the alignment hold and the dock
    assert set(d["magnitudes"]) == {"beta_r1", "beta_r2", "beta_1", "beta_2", "gamma_y", "gamma_x", "beta_align",
                                    "beta_dock"}
    paper = plan_assembly(load_example("asymmetric_pair").to_problem().with_changes(contact=None)).to_dict()
    assert set(paper["magnitudes"]) == {"beta_r1", "beta_r2", "beta_1", "beta_2", "gamma_y", "gamma_x"}


def test_tolerance_validation():
    with pytest.raises(Exception, match="tolerance.position: expected a finite number > 0"):
        Tolerance(position=0.0)
    assert np.isfinite(Tolerance().overlap)
