"""The integrator against the closed forms, region crossings, overlaps and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from shapely.geometry import Polygon

from fieldassembly import InvalidFieldError, Part, Pose, simulate, simulate_many
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.profiles import Constant, FadeOut
from fieldassembly.physics.fields.regions import HalfPlane
from tests.conftest import random_star


@pytest.mark.parametrize("rho, k", [(1.0, 0.3), (0.2, 1.5)], ids=["underdamped", "overdamped"])
def test_radial_centering_matches_corrected_eq9(l_part, rho, k):
    part = l_part.with_density(rho)
    center = np.array([5.0, 0.0])
    start = part.pose_from_centroid(center + [-1.5, 2.2], 0.4)
    traj = simulate(part, Radial(1.0, center=tuple(center)), start, damping=k, duration=40.0)
    offset0 = part.centroid_world(start) - center
    for axis in (0, 1):
        ref = cf.centering(offset0[axis], traj.times, rho, k).position
        np.testing.assert_allclose(traj.centroids[:, axis] - center[axis], ref, atol=1e-8, rtol=0)
    # no torque from a radial field (eq. 10): the angle never changes
    np.testing.assert_allclose(traj.poses[:, 2], 0.4, atol=1e-12)
    # dense output between steps is as accurate
    t_mid = np.linspace(0, 40, 333)
    np.testing.assert_allclose(traj.state_at(t_mid)[:, 0] - center[0],
                               cf.centering(offset0[0], t_mid, rho, k).position, atol=1e-8)


@settings(max_examples=12, deadline=None)
@given(random_star, st.floats(0.2, 5.0), st.floats(0.05, 2.0), st.floats(-2 * math.pi, 2 * math.pi),
       st.floats(-math.pi, math.pi))
def test_curl_rotation_law_for_random_nonconvex_parts(verts, rho, k, turn, theta0):
    part = Part(verts, density=rho)
    beta = cf.curl_beta_for_angle(turn, k)
    center = (-5.0, 0.0)
    # long enough for the remaining spin omega rho / k to fall below 1e-9 of the turn
    duration = math.pi / 2 + (rho / k) * math.log(1e10)
    traj = simulate(part, Curl(beta, center=center, profile=FadeOut()), part.pose_from_centroid(center, theta0),
                    damping=k, duration=duration)
    turned = traj.poses[-1, 2] - theta0
    # eq. 15: theta = beta (pi - 2) / (2 k)
    assert turned == pytest.approx(beta * (math.pi - 2) / (2 * k), rel=1e-6, abs=1e-9)
    # and along the way, the closed-form finite-time response
    ref = cf.first_order_response(beta, traj.times, rho, k, FadeOut()).displacement
    np.testing.assert_allclose(traj.poses[:, 2] - theta0, ref, atol=1e-7 * max(1.0, abs(turn)))
    # zero net force on a centred part: it stays put
    np.testing.assert_allclose(traj.centroids, np.broadcast_to(center, traj.centroids.shape), atol=1e-9)


def test_paper_example_turns_by_pi(l_part):
    # paper section 3.2: k = 0.3, beta = 1.651163 rotates a part by pi (beta is rounded to 7 digits)
    traj = simulate(l_part, Curl(1.651163, center=(0, 0), profile=FadeOut()),
                    l_part.pose_from_centroid((0, 0), 0.0), damping=0.3, duration=120.0)
    assert traj.poses[-1, 2] == pytest.approx(math.pi, abs=2e-6)


@pytest.mark.parametrize("rho, k, angle", [(1.0, 0.3, 0.0), (2.5, 0.8, 2.0), (0.4, 1.7, -1.0)])
def test_push_slides_without_rotating(triangle, rho, k, angle):
    part = triangle.with_density(rho)
    d_wanted = 3.2
    gamma = cf.push_gamma_for_distance(d_wanted, k)
    start = Pose(0.7, -1.1, 0.9)
    duration = math.pi / 2 + (rho / k) * math.log(1e10)
    traj = simulate(part, Push(gamma, angle, profile=FadeOut()), start, damping=k, duration=duration)
    moved = traj.centroids[-1] - traj.centroids[0]
    # eq. 17: d = gamma (pi - 2) / (2 k), along n(phi)
    np.testing.assert_allclose(moved, d_wanted * np.array([math.cos(angle), math.sin(angle)]), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(traj.poses[:, 2], 0.9, atol=1e-12)


@pytest.mark.parametrize("tau", [0.4, 2.5])
def test_time_scaled_fadeout(l_part, tau):
    k = 0.3
    beta = 0.9
    duration = tau * math.pi / 2 + (1.0 / k) * math.log(1e10)
    traj = simulate(l_part, Curl(beta, center=(0, 0), profile=FadeOut(tau=tau)), l_part.pose_from_centroid((0, 0), 0),
                    damping=k, duration=duration)
    # docs/notes.md: G = tau (pi/2 - 1), so theta = beta tau (pi/2 - 1) / k
    assert traj.poses[-1, 2] == pytest.approx(beta * tau * (math.pi / 2 - 1) / k, rel=1e-6)


def test_straddling_motion_matches_independent_integration(l_part):
    """A push confined to x <= 0 moves an L across the boundary line.

    Reference: scipy solve_ivp at rtol 1e-12 whose right-hand side clips with GEOS (shapely) at
    every evaluation, an implementation independent of ours.
    """
    k, rho = 0.4, 1.0
    gamma = 1.0
    field = Push(gamma, 0.3, profile=Constant()).within(HalfPlane((1.0, 0.0), 0.0))
    start = l_part.pose_from_centroid((-2.5, 0.0), 0.35)
    traj = simulate(l_part, field, start, damping=k, duration=12.0)
    assert any(e.kind == "boundary" for e in traj.events)
    half = Polygon([(-100, -100), (0, -100), (0, 100), (-100, 100)])

    def rhs(t, y):
        pose = l_part.pose_from_centroid(y[:2], y[2])
        piece = l_part.polygon_world(pose).intersection(half)
        area = piece.area
        f = gamma * area * np.array([math.cos(0.3), math.sin(0.3)])
        torque = 0.0
        if area > 0:
            r = np.asarray(piece.centroid.coords)[0] - y[:2]
            torque = r[0] * f[1] - r[1] * f[0]
        return [y[3], y[4], y[5], f[0] / l_part.mass - k / rho * y[3], f[1] / l_part.mass - k / rho * y[4],
                torque / l_part.inertia - k / rho * y[5]]

    y0 = np.r_[l_part.centroid_world(start), start.theta, 0, 0, 0]
    ref = solve_ivp(rhs, (0, 12.0), y0, rtol=1e-12, atol=1e-13, method="DOP853", dense_output=True)
    np.testing.assert_allclose(traj.states[-1], ref.y[:, -1], atol=2e-7)
    np.testing.assert_allclose(traj.state_at(6.0), ref.sol(6.0), atol=2e-7)


def test_overlap_is_reported_with_first_time(unit_square):
    # a constant push closes a gap of 0.5; first overlap when d(t) = 0.5 (closed-form response)
    k, gamma = 0.5, 0.4
    field = Push(gamma, 0.0).within(HalfPlane((1, 0), 0.0))
    result = simulate_many([unit_square, unit_square], field, [(-1.5, 0, 0), (0.0, 0, 0)], damping=k, duration=10.0)
    assert result.overlapped
    report = result.first_overlap
    t_contact = brentq(
        lambda t: float(cf.first_order_response(gamma, t, 1.0, k, Constant()).displacement) - 0.5, 0.01, 10.0)
    assert report.first_time == pytest.approx(t_contact, abs=1e-6)
    assert report.max_area > 0.1
    assert report.parts == (0, 1)


def test_no_overlap_when_apart(unit_square, triangle):
    result = simulate_many([unit_square, triangle], Radial(1.0, center=(-3, 0)).within(HalfPlane((1, 0), 0)) +
                           Radial(1.0, center=(3, 0)).within(HalfPlane((-1, 0), 0)),
                           [(-4, 1, 0), (4, -1, 0.3)], damping=0.5, duration=20.0)
    assert not result.overlapped and result.first_overlap is None
    assert len(result.trajectories) == 2
    np.testing.assert_array_equal(result.trajectories[0].times, result.trajectories[1].times)


def test_profile_breakpoints_restart_integration(l_part):
    traj = simulate(l_part, Curl(1.0, profile=FadeOut(t0=0.5)), (0, 0, 0), damping=0.3, duration=5.0)
    kinds = [(e.kind, round(e.time, 12)) for e in traj.events]
    assert ("breakpoint", 0.5) in kinds and ("breakpoint", round(0.5 + math.pi / 2, 12)) in kinds
    assert np.any(np.isclose(traj.times, 0.5 + math.pi / 2, atol=0, rtol=1e-15))


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(damping=0.0), "damping: expected a finite number > 0, got 0.0"),
        (dict(damping=-1.0), "damping: expected a finite number > 0"),
        (dict(duration=float("nan")), "duration: expected a finite number > 0"),
        (dict(duration=-2.0), "duration: expected a finite number > 0, got -2.0"),
    ],
)
def test_bad_simulation_input(unit_square, kwargs, words):
    args = dict(damping=0.3, duration=1.0) | kwargs
    with pytest.raises(InvalidFieldError) as info:
        simulate(unit_square, Radial(1.0), (0, 0, 0), **args)
    assert words in str(info.value)


def test_bad_field_type(unit_square):
    with pytest.raises(InvalidFieldError, match="field: expected a Field, got str"):
        simulate(unit_square, "radial", (0, 0, 0), damping=0.3, duration=1.0)
