"""Seating P1 against P2 with contact (issue 11): the seating push, its dock, and what they achieve.

Reference values: the hand derivation in :mod:`fieldassembly.assembly.planning.seating` (push distance
``d / (1 + 2 b)``, dock stiffness ``k² / (4 rho (1 + b))``, centre ``delta`` past the seat), eq. 6 for
the radial field's resultant, an independent ODE solution (scipy's ``solve_ivp``) for the dock's
approach, and the plan's own tolerance for what the execution must reach.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from scipy.integrate import solve_ivp

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import DockKind, PushKind, plan_assembly
from fieldassembly.assembly.planning.kinds import dock_field
from fieldassembly.assembly.planning.seating import corridor_clearance, is_seat, overdamped_approach
from fieldassembly.assembly.problem import Role, Workspace
from fieldassembly.geometry.pose import Pose
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.fields.affine import Radial

FLUSH = ("asymmetric_pair", "dovetail", "figure1", "l_in_notch", "peg_in_hole", "rectangle_pair", "t_slot")


def _plan(name: str, **changes):
    sc = load_example(name)
    problem = sc.to_problem()
    if changes:
        problem = problem.with_changes(**changes)
    return problem, plan_assembly(problem, sc.planner_settings())


def _with_push_gain(problem, plan, gain: float):
    """The plan with every push magnitude times ``gain`` (a push-gain error)."""
    stages = []
    for stage in plan.stages:
        fields = {side: dataclasses.replace(f, gamma=f.gamma * gain) if isinstance(f, PushKind) else f
                  for side, f in stage.fields.items()}
        stages.append(stage.with_fields(fields))
    return dataclasses.replace(plan, stages=tuple(stages))


@pytest.mark.parametrize("name", FLUSH)
def test_every_flush_example_is_a_seat_and_gets_a_dock(name):
    problem, plan = _plan(name)
    targets = plan.targets
    p1 = problem.inserting.polygon_world(targets[Role.INSERTING])
    p2 = problem.inserted.polygon_world(targets[Role.INSERTED])
    stage = plan.final_push
    side1 = plan.inserting_side
    push = stage.fields[side1]
    assert is_seat(p1, p2, (math.cos(push.parameters["angle"]), math.sin(push.parameters["angle"])),
                   problem.length_scale)
    assert isinstance(push, PushKind) and push.dock is not None and isinstance(stage.fields[side1.other], DockKind)
    assert push.name == "push + dock" and stage.fields[side1.other].name == "dock"
    b = plan.settings.seating_budget
    # the push is planned for d / (1 + 2 b) of the seat distance d (module docstring)
    start = plan.stages[plan.final_push_index - 1].predicted_end[Role.INSERTING]
    d = abs(problem.inserting.centroid_world(targets[Role.INSERTING])[0] - problem.inserting.centroid_world(start)[0])
    assert push.parameters["distance"] == pytest.approx(d / (1 + 2 * b), rel=1e-12)
    # eq. 17 written out for the FadeOut push: d_p = gamma tau (pi/2 - 1) / k
    assert push.parameters["gamma"] == pytest.approx(
        d / (1 + 2 * b) * problem.damping / (push.parameters["tau"] * (math.pi / 2 - 1)), rel=1e-12)
    # critically damped at the gain 1 + b: k² = 4 rho beta (1 + b)
    beta = push.parameters["beta_dock"]
    assert problem.damping ** 2 == pytest.approx(4 * problem.inserting.density * beta * (1 + b), rel=1e-12)
    # the dock comes to rest with P1 half the position tolerance past the seat, along the push: the exact resultant of
    # the stage's field on P1 there (the dock on P1's piece inside the corridor) vanishes, force and torque, while on
    # the seat it presses P1 on along the push (issue 20, point 1: the rest point was 1e-4 to 4e-4 farther on, where
    # the piece's centroid, not P1's, reached the dock's centre)
    n = np.array([math.cos(push.parameters["angle"]), math.sin(push.parameters["angle"])])
    late = float(np.max(stage.duration))
    fld = stage.world_field()
    target = targets[Role.INSERTING]
    rest = Pose(target.x + 0.5 * problem.tolerance.position * n[0], target.y + 0.5 * problem.tolerance.position * n[1],
                target.theta)
    at_rest = fld.wrench(problem.inserting, rest, late)
    on_seat = fld.wrench(problem.inserting, target, late)
    press = float(on_seat.force_world @ n)
    assert press > 0.0
    assert np.hypot(*at_rest.force_world) <= 1e-9 * press
    assert abs(at_rest.torque) <= 1e-9 * press * problem.inserting.radius
    # the corridor holds P1 at the start and keeps the clearance from P2
    corridor = shapely.union_all([shapely.Polygon(r) for r in push.parameters["corridor"]])
    start_poly = problem.inserting.polygon_world(start)
    assert start_poly.difference(corridor).area <= 1e-9 * start_poly.area
    grown = p2.buffer(0.99 * corridor_clearance(problem.inserting, problem.inserted))
    assert corridor.intersection(grown).area <= 1e-12 * p2.area
    assert any(c.name == "seating push" and c.passed for c in plan.checks)


def test_without_a_contact_model_the_final_push_is_the_papers():
    problem, plan = _plan("asymmetric_pair", contact=None)
    push = plan.final_push.fields[plan.inserting_side]
    assert push.name == "push" and push.dock is None
    assert plan.stage("vertical push").fields[plan.inserting_side].name == "push"
    start = plan.stages[plan.final_push_index - 1].predicted_end[Role.INSERTING]
    d = abs(problem.inserting.centroid_world(plan.targets[Role.INSERTING])[0]
            - problem.inserting.centroid_world(start)[0])
    assert push.parameters["distance"] == pytest.approx(d, rel=1e-12)


def test_free_space_target_keeps_the_plain_push():
    problem, plan = _plan("rectangle_in_slot")
    assert problem.contact is not None
    assert plan.final_push.fields[plan.inserting_side].name == "push"


def test_dock_on_a_part_inside_the_corridor_is_the_plain_radial_field():
    # eq. 6: on a part wholly inside the corridor the dock's resultant is that of Radial(beta, c*)
    problem, plan = _plan("figure1")
    p = plan.final_push.fields[plan.inserting_side].parameters
    start = plan.stages[plan.final_push_index - 1].predicted_end[Role.INSERTING]
    dock = dock_field(p["beta_dock"], p["dock_center"], 0.0, p["corridor"])
    plain = Radial(p["beta_dock"], tuple(p["dock_center"]))
    for shift in (0.0, 1.3, 4.0):
        pose = Pose(start.x + math.copysign(shift, math.cos(p["angle"])), start.y + 0.01, start.theta)
        got, want = dock.wrench(problem.inserting, pose, 1.0), plain.wrench(problem.inserting, pose, 1.0)
        np.testing.assert_allclose([*got.force_world, got.torque], [*want.force_world, want.torque],
                                   rtol=1e-12, atol=1e-14)
    # switched on at dock_start: nothing before it
    late = dock_field(p["beta_dock"], p["dock_center"], 5.0, p["corridor"])
    assert late.wrench(problem.inserting, start, 4.999).force_world.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("beta_fraction, speed", [(1.0, 0.0), (0.6, 0.02), (0.2, -0.01)])
def test_overdamped_approach_matches_an_ode_solver(beta_fraction, speed):
    rho, k, gap = 1.3, 0.4, 0.7
    beta = beta_fraction * k * k / (4 * rho)
    u, du, slow = overdamped_approach(gap, speed, rho, k, beta)
    sol = solve_ivp(lambda t, y: [y[1], -(k * y[1] + beta * y[0]) / rho], (0, 60), [gap, -speed],
                    rtol=1e-12, atol=1e-14, dense_output=True)
    for t in (0.5, 5.0, 30.0, 60.0):
        assert u(t) == pytest.approx(sol.sol(t)[0], abs=1e-9)
        assert du(t) == pytest.approx(sol.sol(t)[1], abs=1e-9)
    assert slow == pytest.approx((k - math.sqrt(k * k - 4 * rho * beta)) / (2 * rho), rel=1e-9)


@pytest.mark.parametrize("gain", [pytest.param(0.94, marks=pytest.mark.slow), 1.0,  # the ends in make test
                                  pytest.param(1.06, marks=pytest.mark.slow)])
def test_the_seat_is_reached_for_push_gains_within_the_budget(gain):
    # push gains of +-6 % (3 standard deviations of a 2 % gain error) on both pushes: seated within tolerance,
    # P2 pressed away by about the dock's depth (half the tolerance), penetration within the slop
    problem, plan = _plan("asymmetric_pair")
    result = execute(problem, _with_push_gain(problem, plan, gain))
    assert result.success, result.failure
    assert result.contact.pair == "seated"
    assert result.errors.position < 0.1 * problem.tolerance.position
    assert result.errors.inserted_position < problem.tolerance.position
    assert result.contact.max_penetration <= result.contact.slop * 1.1


def test_a_push_planned_past_the_seat_shoves_an_off_axis_pair_apart():
    # the design this module replaces (seating docstring): a push 10 % past the seat on the asymmetric pair's
    # off-centre slot turns P2 and leaves P1 off its seat by more than the tolerance
    problem, plan = _plan("asymmetric_pair", contact=None)
    problem = problem.with_changes(contact=ContactSettings())
    index = plan.final_push_index
    stage = plan.stages[index]
    side = plan.inserting_side
    f = stage.fields[side]
    past = PushKind(f.gamma / 0.9, f.angle, f.distance, f.tau)
    shoved = dataclasses.replace(plan, stages=plan.stages[:index] + (stage.with_fields({side: past}),))
    result = execute(problem, shoved)
    assert not result.success
    assert result.errors.inserted_orientation > 0.01          # P2 turned by the off-axis impact
    assert result.errors.position > problem.tolerance.position


@pytest.mark.slow
def test_halving_the_contact_step_changes_the_final_pose_by_less_than_a_tenth_of_the_tolerance():
    # acceptance 2 of issue 11
    problem, plan = _plan("asymmetric_pair")
    base = execute(problem, plan)
    half = execute(problem.with_changes(contact=dataclasses.replace(problem.contact, step_scale=0.5)), plan)
    assert base.contact.engine_steps > 0 and half.contact.engine_steps > 1.5 * base.contact.engine_steps
    for role in (Role.INSERTING, Role.INSERTED):
        a, b = base.final_poses[role], half.final_poses[role]
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.1 * problem.tolerance.position
        assert abs(a.theta - b.theta) < 0.1 * problem.tolerance.orientation
    assert abs(base.errors.position - half.errors.position) < 0.1 * problem.tolerance.position


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in FLUSH if n != "asymmetric_pair"])
def test_every_flush_example_seats_at_the_budgets_gains(name):
    problem, plan = _plan(name)
    for gain in (0.94, 1.06):
        result = execute(problem, _with_push_gain(problem, plan, gain))
        assert result.success, (name, gain, result.failure)
        assert result.contact.pair == "seated"


def test_the_alignment_hold_is_checked_against_the_half_plane():
    """The vertical push's hold is checked with the gain budget's worst stray, not only its nominal end.

    In a workspace 3.6 high the raised position (y 0.706) lies inside the half plane's allowed band
    [-1.4, 1.4], so the nominal check passes, but a push gain of 1.1 could carry P1 1.03 past it.
    """
    sc = load_example("asymmetric_pair")
    checks = {c.name: c for c in plan_assembly(sc.to_problem(), sc.planner_settings()).checks}
    assert checks["alignment hold"].passed
    low = sc.to_problem().with_changes(workspace=Workspace(20.0, 3.6), inserting_pose=Pose(-5.5, 0.0, 1.3),
                                       inserted_pose=Pose(4.0, -0.5, -0.4))
    checks = {c.name: c for c in plan_assembly(low, sc.planner_settings()).checks}
    assert checks["workspace (vertical push stays in the half plane)"].passed
    assert not checks["alignment hold"].passed
