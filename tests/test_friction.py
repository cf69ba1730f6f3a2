"""Coulomb plus viscous friction: exact resultants, the stick test, stick–slip, dead zones."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldassembly import InvalidFieldError, Part, Pose
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.base import Wrench
from fieldassembly.physics.fields.nonaffine import FunctionField
from fieldassembly.physics.fields.profiles import FadeOut, UserProfile
from fieldassembly.physics.friction import (
    CoulombFriction,
    FrictionSettings,
    friction_wrench,
    holding_ratio,
    radial_dead_zone,
    radial_stop_position,
    simulate_with_friction,
)
from fieldassembly.studies.friction_study import errors_under_friction, three_stage_sequence
from tests.conftest import random_star

SHAPES = reference_shapes()
UNIT = Part([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], name="unit")
# ∫ |p| dA over the unit square centred on the origin: (sqrt 2 + ln(1 + sqrt 2)) / 6 (hand derivation)
UNIT_SPREAD = (math.sqrt(2.0) + math.log(1.0 + math.sqrt(2.0))) / 6.0


# ----------------------------------------------------------------------------------------------
# Friction resultants and the stick test
# ----------------------------------------------------------------------------------------------


def test_sliding_friction_in_pure_translation_and_rotation():
    part = SHAPES["L"]
    pose = (0.3, -0.2, 0.7)
    w = friction_wrench(part, pose, (0.0, -3.0, 0.0), 0.4, gravity=2.0)
    # hand derivation: F = -mu rho g S v/|v|, no torque
    assert np.allclose(w.force_world, [0.0, 0.4 * 2.0 * part.area])
    assert abs(w.torque) < 1e-15
    w = friction_wrench(UNIT, (0.0, 0.0, 0.0), (0.0, 0.0, 2.0), 0.5)
    assert np.allclose(w.force_world, 0.0, atol=1e-15)
    assert w.torque == pytest.approx(-0.5 * UNIT_SPREAD, rel=1e-13)


def test_sliding_friction_matches_quadrature_for_a_general_motion():
    part = SHAPES["dovetail"]
    pose = Pose(0.2, 0.1, 0.4)
    c = part.centroid_world(pose)
    v, omega = np.array([0.0, 2.5]), 1.0  # instantaneous center c + (-2.5, 0): outside the part
    mu, g = 0.3, 1.5

    def density(x, y, t):
        vx = v[0] - omega * (y - c[1])
        vy = v[1] + omega * (x - c[0])
        s = np.hypot(vx, vy)
        return -mu * g * vx / s, -mu * g * vy / s

    ref = FunctionField(density, order=24).wrench(part, pose, 0.0)
    w = friction_wrench(part, pose, (*v, omega), mu, gravity=g)
    assert np.allclose(w.force_world, ref.force_world, atol=1e-12)
    assert w.torque == pytest.approx(ref.torque, abs=1e-12)


def test_sliding_friction_is_continuous_into_pure_translation():
    part = SHAPES["T"]
    v = np.array([1.0, 0.5])
    # near translation T = -omega u·J u / |v| to first order (hand derivation, module docstring)
    u = v / np.linalg.norm(v)
    slope = -float(u @ part.second_moments @ u) / float(np.linalg.norm(v))
    for omega in (1e-9, 1e-6, 1e-3):
        w = friction_wrench(part, (0, 0, 0), (*v, omega), 1.0)
        assert w.torque == pytest.approx(omega * slope, abs=1e-14 + 10 * omega ** 2)
        assert np.allclose(w.force_world, -part.area * u, atol=10 * omega)
    # and the quadrature and closed-form branches meet where the instantaneous center is 4 radii out
    omega = float(np.linalg.norm(v)) / (4.0 * part.radius)
    a = friction_wrench(part, (0, 0, 0), (*v, omega * (1 + 1e-12)), 1.0)
    b = friction_wrench(part, (0, 0, 0), (*v, omega * (1 - 1e-12)), 1.0)
    assert np.allclose(a.force_world, b.force_world, atol=1e-11) and a.torque == pytest.approx(b.torque, abs=1e-11)


def test_holding_ratio_for_pure_force_and_pure_torque():
    # hand derivations: a pure force needs |F| / (rho g S); a pure torque on a centrally symmetric
    # part needs T / (rho g ∫|p - c|)
    assert holding_ratio(UNIT, (0, 0, 0), Wrench(np.array([0.3, -0.4]), 0.0)).ratio == pytest.approx(0.5, rel=1e-9)
    test = holding_ratio(UNIT, (0, 0, 0), Wrench(np.zeros(2), 0.1), gravity=2.0)
    assert test.ratio == pytest.approx(0.1 / (2.0 * UNIT_SPREAD), rel=1e-9)
    assert test.direction[2] > 0 and np.allclose(test.direction[:2], 0.0, atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(random_star, st.floats(-math.pi, math.pi), st.floats(0.1, 3.0))
def test_pure_force_needs_its_magnitude_over_the_weight_for_any_part(star, direction, magnitude):
    # hand derivation: a uniform friction density opposite F gives the force with no torque, and no
    # distribution bounded by mu rho g gives more than mu rho g S
    part = Part(star, density=1.7)
    force = magnitude * np.array([math.cos(direction), math.sin(direction)])
    test = holding_ratio(part, (0.3, -0.2, direction), Wrench(force, 0.0), gravity=2.0)
    assert test.ratio == pytest.approx(magnitude / (1.7 * 2.0 * part.area), rel=1e-7)


def test_holding_ratio_lies_between_the_outer_box_and_the_inner_diamond():
    # no friction distribution exceeds S in force or ∫|p - c| in torque (outer box); the limit set
    # contains the diamond spanned by (±S, 0) and (0, ±min_q ∫|p - q|) (convexity), which bounds it
    from scipy import optimize

    from fieldassembly.geometry.polygons import radial_integrals

    part = SHAPES["L"]
    rings_c = [r - part.centroid for r in part.rings_local]
    spread_c = radial_integrals(rings_c, np.zeros(2)).distance
    pure = optimize.minimize(lambda q: radial_integrals(rings_c, q).distance, np.zeros(2), method="Nelder-Mead",
                             options={"xatol": 1e-10, "fatol": 1e-14}).fun
    for f, t in [((0.3, 0.1), 0.05), ((0.0, 0.2), -0.2), ((-0.1, 0.0), 0.4)]:
        ratio = holding_ratio(part, (0, 0, 0), Wrench(np.array(f), t)).ratio
        assert ratio >= max(np.hypot(*f) / part.area, abs(t) / spread_c) - 1e-9
        assert ratio <= np.hypot(*f) / part.area + abs(t) / pure + 1e-9


# ----------------------------------------------------------------------------------------------
# Acceptance 5: the dead zone
# ----------------------------------------------------------------------------------------------


def test_radial_dead_zone_closed_form():
    # mu_s rho g / beta (module docstring): 0.2 * 1.5 * 9.81 / 2
    assert radial_dead_zone(CoulombFriction(0.2, 0.1, 9.81), 1.5, 2.0) == pytest.approx(1.4715)
    assert radial_dead_zone(CoulombFriction(0.2, 0.1, 9.81), 1.5, 2.0, kind="kinetic") == pytest.approx(0.73575)


@pytest.mark.parametrize("mu_s, mu_k", [(0.1, 0.1), (0.15, 0.1), (0.05, 0.02)])
def test_overdamped_part_stops_at_the_dead_zone_edge(mu_s, mu_k):
    # heavily damped, the part creeps to where beta S r = mu_k rho g S and sticks there
    part = SHAPES["L"]
    friction = CoulombFriction(mu_s, mu_k)
    traj = simulate_with_friction(part, Radial(1.0), part.pose_from_centroid((1.1, 0.6), 0.4), 3.0, friction, 120.0)
    r = float(np.hypot(*traj.final_state[:2]))
    assert traj.stuck
    assert r == pytest.approx(radial_dead_zone(friction, part.density, 1.0, "kinetic"), abs=1e-8)
    # within the stop tolerance k stop_speed / beta of the static edge (FrictionSettings)
    assert r <= radial_dead_zone(friction, part.density, 1.0) + 1e-8
    assert traj.final_state[2] == pytest.approx(0.4, abs=1e-12)   # the radial field exerts no torque


@pytest.mark.parametrize("x0, mu_s, mu_k", [(1.3, 0.1, 0.1), (1.3, 0.15, 0.1), (-2.0, 0.03, 0.02)])
def test_underdamped_part_stops_where_the_closed_form_swings_end(x0, mu_s, mu_k):
    part = SHAPES["T_slot"]
    friction = CoulombFriction(mu_s, mu_k)
    traj = simulate_with_friction(part, Radial(1.0), part.pose_from_centroid((x0, 0.0), 1.0), 0.3, friction, 300.0)
    expected = radial_stop_position(x0, part.density, 0.3, friction)
    assert traj.stuck
    assert traj.final_state[0] == pytest.approx(expected, abs=1e-8)
    assert abs(traj.final_state[1]) < 1e-12
    assert abs(expected) <= radial_dead_zone(friction, part.density)
    # no chattering: one slip per swing, then a single stick
    slips = [p for p in traj.phases if p[2] == "slip"]
    assert len(slips) <= 40 and traj.phases[-1][2] == "stick"


def test_a_part_inside_the_dead_zone_never_moves():
    part = SHAPES["peg"]
    start = part.pose_from_centroid((0.05, 0.0), 0.2)
    traj = simulate_with_friction(part, Radial(1.0), start, 0.3, CoulombFriction(0.1, 0.08), 50.0)
    assert traj.phases == ((0.0, 50.0, "stick"),)
    assert np.allclose(traj.final_state[:3], [0.05, 0.0, 0.2])


def test_breakaway_time_under_a_ramped_push():
    # hand derivation: the push gamma t S breaks static friction mu_s rho g S at t = mu_s rho g / gamma
    ramp = UserProfile(lambda t: t, support=(0.0, 10.0))
    part = SHAPES["square"]
    friction = CoulombFriction(0.3, 0.2)
    traj = simulate_with_friction(part, Push(1.0, 0.0, profile=ramp), (0, 0, 0), 0.5, friction, 1.0)
    stick, slip = traj.phases[0], traj.phases[1]
    assert stick[2] == "stick" and slip[2] == "slip"
    assert stick[1] == pytest.approx(0.3, abs=1e-9)
    assert traj.final_state[0] > 0


def test_a_weak_curl_is_held_and_a_strong_one_turns_less_than_without_friction():
    part = SHAPES["square"]
    friction = CoulombFriction(0.1, 0.1)
    # the curl's torque beta g(t) I/rho against the pure-torque limit mu rho g ∫|p - c|
    limit = friction.static * UNIT_SPREAD
    weak = simulate_with_friction(part, Curl(0.9 * limit * part.density / part.inertia, center=(0.5, 0.5),
                                             profile=FadeOut()), (0, 0, 0), 0.3, friction, 10.0)
    assert weak.phases == ((0.0, 10.0, "stick"),)
    strong = simulate_with_friction(part, Curl(1.0, center=(0.5, 0.5), profile=FadeOut()), (0, 0, 0), 0.3,
                                    friction, 40.0)
    assert strong.stuck
    # the engine starts every slip from a seed speed of 100 stop_speed at the part's reach (its radius
    # about the centroid); that spin adds at most seed / (k/rho) to the turn, the tolerance here
    seed_spin = 100 * FrictionSettings().stop_speed / (math.sqrt(2) / 2)
    assert strong.final_state[2] == pytest.approx(coulomb_curl_turn(1.0, 0.3, 0.1), abs=seed_spin / 0.3 + 1e-9)
    # eq. 15 without friction turns (pi - 2) / (2 k) = 1.90; the dead torque takes away more than half of it
    assert strong.final_state[2] < 0.5 * (math.pi - 2) / (2 * 0.3)


def coulomb_curl_turn(beta: float, damping: float, mu: float) -> float:
    """The turn of the centred unit square under the paper's curl with Coulomb friction (rho = g = 1).

    Hand derivation: the square turns about its centroid (it is centrally symmetric, so the friction
    force cancels); with J = 1/6 its polar second moment, the curl's torque is beta g(t) J, the
    damping's -k omega J (docs/notes.md), and sliding friction's -mu ∫|p - c| dA sign(omega). It slips
    from t = 0 (beta J > mu ∫|p - c|) until omega returns to zero, and sticks for good from there when
    the curl's torque is inside the static limit (g decreases). Integrated by solve_ivp.
    """
    from scipy.integrate import solve_ivp

    inertia = 1.0 / 6.0
    dead = mu * UNIT_SPREAD

    def rhs(t, y):
        g = 1.0 - math.sin(t) if t < math.pi / 2 else 0.0
        return [y[1], (beta * g * inertia - damping * y[1] * inertia - dead) / inertia]

    def stops(t, y):
        return y[1]

    stops.terminal, stops.direction = True, -1.0
    on = solve_ivp(rhs, (0.0, math.pi / 2), [0.0, 0.0], events=stops, rtol=1e-12, atol=1e-14, method="DOP853")
    run = on if on.status == 1 else solve_ivp(rhs, (math.pi / 2, 40.0), on.y[:, -1], events=stops, rtol=1e-12,
                                              atol=1e-14, method="DOP853")
    t_stop, (theta, _) = run.t_events[0][0], run.y_events[0][0]
    g_stop = 1.0 - math.sin(t_stop) if t_stop < math.pi / 2 else 0.0
    assert beta * g_stop * inertia <= dead  # it sticks where it stops
    return float(theta)


# ----------------------------------------------------------------------------------------------
# The three-stage sequence and its errors as a function of mu
# ----------------------------------------------------------------------------------------------


def test_three_stage_sequence_is_planned_from_the_closed_forms():
    part = SHAPES["L"]
    stages = three_stage_sequence(part, Pose(1.0, 0.8, 0.3), Pose(0.5, -0.2, 2.0), 0.3)
    assert [s.name for s in stages] == ["centering", "rotation", "translation"]
    assert isinstance(stages[0].field, Radial)
    # eq. 15: beta = k theta / G for the turn 2.0 - 0.3
    assert stages[1].field.beta == pytest.approx(0.3 * 1.7 / (math.pi / 2 - 1))
    # each stage, simulated without friction from its ideal start, leaves exactly the 1e-6 it was timed
    # for (three_stage_sequence's tolerance): its duration is the last time the residual is above it
    from fieldassembly import simulate

    target = Pose(0.5, -0.2, 2.0)
    starts = [part.pose_from_centroid(part.centroid_world(Pose(1.0, 0.8, 0.3)), 0.3),
              part.pose_from_centroid((0.0, 0.0), 0.3), part.pose_from_centroid((0.0, 0.0), 2.0)]
    residual = [
        lambda run: np.hypot(*run.centroids[-1]),
        lambda run: abs(2.0 - run.final_pose.theta),
        lambda run: np.hypot(*(run.centroids[-1] - part.centroid_world(target))),
    ]
    for stage, start, left in zip(stages, starts, residual):
        run = simulate(part, stage.field, start, damping=0.3, duration=stage.duration)
        # the integrator reproduces closed-form trajectories to about 1e-9 (IntegratorSettings)
        assert left(run) == pytest.approx(1e-6, abs=1e-9), stage.name


def test_final_errors_grow_with_mu_and_the_centering_error_stays_in_the_dead_zone():
    part = SHAPES["L"]
    rows = errors_under_friction(part, Pose(1.0, 0.8, 0.3), Pose(0.5, -0.2, 2.0), [0.0, 0.01, 0.05], damping=0.3)
    assert rows[0].position_error < 1e-5 and abs(rows[0].orientation_error) < 1e-5
    assert rows[0].position_error < rows[1].position_error < rows[2].position_error
    assert abs(rows[0].orientation_error) < abs(rows[1].orientation_error) < abs(rows[2].orientation_error)
    for row in rows:
        # plus the frictionless plan's own residual (1e-6, three_stage_sequence's tolerance)
        assert row.stages[0].position_error <= row.centering_dead_zone + 1e-6


# ----------------------------------------------------------------------------------------------
# Bad inputs
# ----------------------------------------------------------------------------------------------


def test_bad_friction_inputs_raise():
    with pytest.raises(InvalidFieldError, match="kinetic <= static"):
        CoulombFriction(0.1, 0.2)
    with pytest.raises(InvalidFieldError, match="coefficients >= 0"):
        CoulombFriction(-0.1, -0.2)
    with pytest.raises(InvalidFieldError, match="gravity: expected > 0"):
        CoulombFriction(0.1, 0.1, gravity=0.0)
    with pytest.raises(InvalidFieldError, match="'static' or 'kinetic'"):
        radial_dead_zone(CoulombFriction(0.1, 0.1), 1.0, 1.0, kind="rolling")
    with pytest.raises(InvalidFieldError, match="static_ratio: expected >= 1"):
        errors_under_friction(UNIT, (0, 0, 0), (1, 0, 0), [0.1], static_ratio=0.5)
    with pytest.raises(InvalidFieldError, match="damping: expected a finite number > 0"):
        simulate_with_friction(UNIT, Radial(1.0), (0, 0, 0), 0.0, CoulombFriction(0.1, 0.1), 1.0)
    with pytest.raises(InvalidFieldError, match="friction: expected a CoulombFriction"):
        simulate_with_friction(UNIT, Radial(1.0), (0, 0, 0), 1.0, 0.1, 1.0)
    with pytest.raises(InvalidFieldError, match="stop_speed: expected a number > 0"):
        FrictionSettings(stop_speed=0.0)
