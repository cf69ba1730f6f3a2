"""Equilibria of parts in static potential fields (elliptic, squeeze, radial plus gravity) and landscapes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize
from shapely import affinity
from shapely.geometry import Polygon, box

from fieldassembly import InvalidFieldError, InvalidGeometryError, Part
from fieldassembly.geometry.polygons import pivot_point
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.dynamics import IntegratorSettings, simulate
from fieldassembly.physics.fields.affine import Affine, Curl, Elliptic, Push, Radial, RadialGravity
from fieldassembly.physics.fields.nonaffine import FunctionField, UnitRadial, squeeze
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.fields.regions import HalfPlane
from fieldassembly.studies.statics import equilibria, orientation_landscape
from tests.conftest import random_star

SHAPES = reference_shapes()
FAST = IntegratorSettings(rtol=1e-9, atol=1e-11)


def rectangle(w: float, h: float, name: str = "rect") -> Part:
    return Part([[0, 0], [w, 0], [w, h], [0, h]], name=name)


def angle_gap(a: float, b: float, period: float = 2 * math.pi) -> float:
    return abs(math.remainder(a - b, period))


# ----------------------------------------------------------------------------------------------
# Elliptic field on a rectangle
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha, beta", [(1.0, 2.0), (3.0, 0.5)])
def test_elliptic_rectangle_has_two_stable_orientations_long_axis_along_weak_axis(alpha, beta):
    part = rectangle(2.0, 0.8)
    eqs = equilibria(part, Elliptic(alpha, beta, center=(0.4, -0.3)))
    stable = [e for e in eqs if e.stability == "stable"]
    assert len(stable) == 2
    assert angle_gap(stable[0].theta, stable[1].theta + math.pi) < 1e-12
    weak = np.array([1.0, 0.0]) if alpha < beta else np.array([0.0, 1.0])
    for e in stable:
        # the long axis is the principal direction with the larger second moment of area
        values, vectors = np.linalg.eigh(part.second_moments_world(e.theta))
        assert abs(abs(vectors[:, 1] @ weak) - 1.0) < 1e-12
        assert np.allclose(part.centroid_world(e.pose), (0.4, -0.3), atol=1e-12)
        # hand derivation (docs/notes.md: torque (alpha - beta) Jxy): stiffness = (J1 - J2)|alpha - beta|
        assert e.stiffness == pytest.approx((values[1] - values[0]) * abs(alpha - beta), rel=1e-12)
    assert sum(e.stability == "unstable" for e in eqs) == 2


@pytest.mark.parametrize("field, damping, duration", [  # the elliptic field in make check, all in make test
    (Elliptic(1.0, 2.0), 0.5, 100.0),
    pytest.param(squeeze(0.0), 1.0, 60.0, marks=pytest.mark.slow),
    # the pendulum mode is slow (stiffness ~0.012): damp it near critically
    pytest.param(UnitRadial(1.0) + Push(0.1, -math.pi / 2), 0.25, 300.0, marks=pytest.mark.slow),
], ids=["elliptic", "squeeze", "radial+gravity"])
def test_every_equilibrium_is_checked_by_a_long_simulation(field, damping, duration):
    part = SHAPES["L"]
    for e in equilibria(part, field):
        w = field.wrench(part, e.pose, 0.0)
        assert np.linalg.norm(w.force_world) < 1e-10 * part.area and abs(w.torque) < 1e-10 * part.area
        start = part.pose_from_centroid(part.centroid_world(e.pose), e.theta + 0.05)
        traj = simulate(part, field, start, damping=damping, duration=duration, settings=FAST)
        if e.stability == "stable":
            assert angle_gap(traj.states[-1, 2], e.theta) < 1e-4
        else:
            assert angle_gap(traj.states[-1, 2], e.theta) > 0.2


def test_square_in_an_elliptic_field_is_a_neutral_continuum():
    square = rectangle(1.0, 1.0, "square")
    eqs = equilibria(square, Elliptic(1.0, 2.0))
    assert len(eqs) == 1
    assert eqs[0].stability == "neutral"
    assert eqs[0].theta_range == (0.0, 2 * math.pi)
    # the field exerts no torque at any orientation (docs/notes.md: isotropic J)
    for theta in np.linspace(0, 2 * math.pi, 7):
        assert abs(Elliptic(1.0, 2.0).wrench(square, square.pose_from_centroid((0, 0), theta), 0.0).torque) < 1e-15


# ----------------------------------------------------------------------------------------------
# Squeeze field, checked against an independent shapely calculation
# ----------------------------------------------------------------------------------------------


def shapely_squeeze_torque(part: Part, theta: float) -> float:
    """Independent turn function: bisect the rotated polygon with shapely, torque from the halves."""
    poly = affinity.rotate(Polygon(part.vertices_local, list(part.holes_local)), theta, origin=tuple(part.centroid),
                           use_radians=True)
    big = 10.0 * (part.radius + 1.0)
    area = poly.area

    def below(s: float) -> float:
        return poly.intersection(box(-big, -big, big, s)).area - area / 2

    lo, hi = poly.bounds[1], poly.bounds[3]
    s = optimize.brentq(below, lo, hi, xtol=1e-14)
    low = poly.intersection(box(-big, -big, big, s))
    high = poly.intersection(box(-big, s, big, big))
    c = np.array(poly.centroid.coords[0])
    # unit forces toward the line y = s: +y on the lower half, -y on the upper half
    return (low.centroid.x - c[0]) * low.area - (high.centroid.x - c[0]) * high.area


def shapely_squeeze_roots(part: Part, n: int = 240) -> list[float]:
    grid = np.linspace(0.0, 2 * math.pi, n + 1)
    vals = [shapely_squeeze_torque(part, t) for t in grid]
    roots = []
    for a, b, va, vb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if abs(va) < 1e-12:
            roots.append(a)
        elif va * vb < 0:
            roots.append(optimize.brentq(lambda t: shapely_squeeze_torque(part, t), a, b, xtol=1e-12))
    unique: list[float] = []
    for r in roots:
        if all(angle_gap(r, u) > 1e-8 for u in unique):
            unique.append(r)
    return unique


@pytest.mark.parametrize("name", ["rectangle", "L", "peg", "triangle"])
def test_squeeze_equilibria_match_an_independent_shapely_calculation(name):
    part = SHAPES[name]
    eqs = equilibria(part, squeeze(0.0))
    ours = sorted(e.theta for e in eqs)
    ref = sorted(shapely_squeeze_roots(part))
    assert len(ours) == len(ref)
    for a, b in zip(ours, ref):
        assert angle_gap(a, b) < 1e-7
    for e in eqs:
        # translational equilibrium: the line bisects the area, free along the line
        assert e.free_directions == ((1.0, 0.0),) or np.allclose(np.abs(e.free_directions), [[1.0, 0.0]])
        below = Polygon(e.pose.to_world(part.vertices_local)).intersection(box(-50, -50, 50, 0.0)).area
        assert below == pytest.approx(part.area / 2, rel=1e-10)


def test_square_squeeze_is_stable_with_a_diagonal_across_the_line():
    # hand derivation: U = ∫|y| dA is s³/4 edge-on and s³/(3 sqrt 2) diagonal-on, so the diagonal wins
    square = SHAPES["square"]
    eqs = equilibria(square, squeeze(0.0))
    stable = sorted(e.theta for e in eqs if e.stability == "stable")
    assert np.allclose(stable, [math.pi / 4 + j * math.pi / 2 for j in range(4)], atol=1e-9)
    by_theta = {round(e.theta, 6): e.energy for e in eqs}
    assert by_theta[round(math.pi / 4, 6)] == pytest.approx(1 / (3 * math.sqrt(2)), rel=1e-12)
    assert by_theta[0.0] == pytest.approx(0.25, rel=1e-12)


def test_triangle_squeeze_equilibria_repeat_every_pi_over_3():
    # docs/notes.md: an equilateral triangle (r = 3) has a squeeze period 2 pi / (r (1 + r mod 2)) = pi/3
    tri = SHAPES["triangle"]
    eqs = equilibria(tri, squeeze(0.0))
    assert len(eqs) == 12
    for kind in ("stable", "unstable"):
        thetas = [e.theta for e in eqs if e.stability == kind]
        assert len(thetas) == 6
        for t in thetas:
            assert angle_gap(t, thetas[0], math.pi / 3) < 1e-9


@pytest.mark.slow
def test_squeeze_stable_equilibrium_holds_in_a_long_simulation():
    tri = SHAPES["triangle"]
    eq = next(e for e in equilibria(tri, squeeze(0.0)) if e.stability == "stable")
    start = tri.pose_from_centroid((0.2, 0.1), eq.theta + 0.3)
    traj = simulate(tri, squeeze(0.0), start, damping=2.0, duration=60.0, settings=FAST)
    assert angle_gap(traj.states[-1, 2], eq.theta) < 1e-5
    # the centroid sits at the equilibrium's distance from the line (free along it)
    assert traj.states[-1, 1] == pytest.approx(tri.centroid_world(eq.pose)[1], abs=1e-5)


def test_squeeze_potential_and_torque_are_consistent():
    # -dU/dtheta = tau at fixed centroid and -dU/dc = F, by central differences of the exact energy
    from fieldassembly.studies.statics import PotentialModel as _Model
    from fieldassembly.studies.statics import potential_terms as _potential_terms

    part = SHAPES["T_slot"]
    model = _Model(part, _potential_terms(squeeze(0.3, magnitude=1.7) + Radial(0.4)))
    c, theta, d = np.array([0.12, -0.05]), 0.7, 1e-6
    force, torque = model.wrench(c, theta)
    de = (model.energy(c, theta + d) - model.energy(c, theta - d)) / (2 * d)
    assert -de == pytest.approx(torque, rel=1e-7)
    for j in range(2):
        e = np.zeros(2)
        e[j] = d
        assert -(model.energy(c + e, theta) - model.energy(c - e, theta)) / (2 * d) == pytest.approx(force[j], rel=1e-7)
    # and the force/torque agree with fields.py's clipped resultants (an independent code path)
    w = (squeeze(0.3, magnitude=1.7) + Radial(0.4)).wrench(part, part.pose_from_centroid(c, theta), 0.0)
    assert np.allclose(w.force_world, force, atol=1e-13)
    assert w.torque == pytest.approx(torque, abs=1e-13)


@settings(max_examples=25, deadline=None)
@given(random_star, st.floats(-math.pi, math.pi), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_energy_gradient_is_the_exact_wrench_for_random_parts(star, theta, cx, cy):
    # invariant: -dU/d(c, theta) = (F, T) for a sum of every kind of potential term
    from fieldassembly.studies.statics import PotentialModel as _Model
    from fieldassembly.studies.statics import potential_terms as _potential_terms

    part = Part(star)
    fld = squeeze(0.4) + Elliptic(0.7, 1.9, center=(0.1, 0.0)) + UnitRadial(0.5, center=(0.2, -0.1))
    model = _Model(part, _potential_terms(fld))
    c, d = np.array([cx, cy]), 1e-6
    force, torque = model.wrench(c, theta)
    scale = part.area * (1.0 + part.radius)
    de = (model.energy(c, theta + d) - model.energy(c, theta - d)) / (2 * d)
    assert abs(-de - torque) <= 1e-6 * scale * part.radius
    for j in range(2):
        e = np.zeros(2)
        e[j] = d
        dj = (model.energy(c + e, theta) - model.energy(c - e, theta)) / (2 * d)
        assert abs(-dj - force[j]) <= 1e-6 * scale


# ----------------------------------------------------------------------------------------------
# Radial plus gravity
# ----------------------------------------------------------------------------------------------


def test_radial_plus_gravity_gives_a_part_with_an_off_centroid_pivot_a_unique_stable_orientation():
    part = SHAPES["L"]
    assert np.linalg.norm(pivot_point(part) - part.centroid) > 0.05
    fld = UnitRadial(1.0) + Push(0.1, -math.pi / 2)
    eqs = equilibria(part, fld)
    stable = [e for e in eqs if e.stability == "stable"]
    unstable = [e for e in eqs if e.stability == "unstable"]
    assert len(stable) == 1 and len(unstable) == 1
    # hand derivation: T = (o - c) × F_radial and F_radial = -S g at equilibrium, so the centroid is
    # straight below the center (stable) or above it (unstable)
    c_stable = part.centroid_world(stable[0].pose)
    c_unstable = part.centroid_world(unstable[0].pose)
    assert abs(c_stable[0]) < 1e-9 and c_stable[1] < 0
    assert abs(c_unstable[0]) < 1e-9 and c_unstable[1] > 0
    # damping near critical for the slow pendulum mode (stiffness ~0.012) so 300 time units settle it
    traj = simulate(part, fld, part.pose_from_centroid((0.2, 0.0), stable[0].theta + 1.0), damping=0.25,
                    duration=300.0, settings=FAST)
    assert angle_gap(traj.states[-1, 2], stable[0].theta) < 1e-5
    assert np.allclose(traj.states[-1, :2], c_stable, atol=1e-5)


def test_stronger_gravity_creates_a_second_stable_orientation():
    # the paper's complaint: no rule for the gravity magnitude
    part = SHAPES["L"]
    kinds = [e.stability for e in equilibria(part, UnitRadial(1.0) + Push(0.4, -math.pi / 2))]
    assert kinds.count("stable") == 2


def test_linear_radial_plus_gravity_cannot_orient_anything():
    # the linear radial field's pivot is the centroid for every part: no torque, a neutral continuum
    eqs = equilibria(SHAPES["L"], RadialGravity(1.0, (0.0, -0.3)))
    assert [e.stability for e in eqs] == ["neutral"]
    assert np.allclose(SHAPES["L"].centroid_world(eqs[0].pose), (0.0, -0.3), atol=1e-12)


def test_gravity_stronger_than_the_radial_field_has_no_equilibrium():
    assert equilibria(SHAPES["square"], UnitRadial(1.0) + Push(1.5, -math.pi / 2)) == []
    assert equilibria(SHAPES["square"], Push(1.0, 0.3)) == []


# ----------------------------------------------------------------------------------------------
# Landscapes and bad inputs
# ----------------------------------------------------------------------------------------------


def test_orientation_landscape_and_figure():
    part = SHAPES["peg"]
    land = orientation_landscape(part, Elliptic(1.0, 2.0), samples=73)
    assert land.energy is not None and len(land.equilibria) == 4
    # the reduced torque is -dU*/dtheta
    slope = np.gradient(land.energy, land.thetas)
    assert np.allclose(-slope[5:-5], land.torque[5:-5], atol=2e-2 * np.abs(land.torque).max())
    curl = orientation_landscape(part, Curl(1.0), samples=13)
    assert curl.energy is None and np.allclose(curl.torque, part.inertia / part.density)
    from fieldassembly.app.viz.orientation import plot_orientation_landscapes

    fig = plot_orientation_landscapes(part, samples=37)
    assert len(fig.axes) == 8


@pytest.mark.parametrize("field, words", [
    (Curl(1.0), "curl part"),
    (Radial(1.0, profile=FadeOut()), "static field"),
    (FunctionField(lambda x, y, t: (x, y)), "static potential field"),
    (Radial(1.0).within(HalfPlane((1.0, 0.0), 0.0)), "constant push confined to one half-plane"),
    (Push(1.0, 0.3).within(HalfPlane((1.0, 0.0), 0.0)), "normal to the boundary line"),
    (UnitRadial(1.0).within(HalfPlane((1.0, 0.0), 0.0)), "region=None"),
    (Affine(np.zeros((2, 2))), "zero everywhere"),
])
def test_equilibria_rejects_fields_without_a_known_potential(field, words):
    with pytest.raises(InvalidFieldError, match=words):
        equilibria(SHAPES["square"], field)


def test_bad_inputs_name_what_was_expected():
    with pytest.raises(InvalidGeometryError, match="expected a Part"):
        equilibria("square", Radial(1.0))
    with pytest.raises(InvalidFieldError, match="integer >= 8"):
        equilibria(SHAPES["square"], Radial(1.0), samples=3)
    with pytest.raises(InvalidFieldError, match="UnitRadial.center"):
        UnitRadial(1.0, center=(0.0, math.nan))
    # a field without a potential is evaluated at a given centroid and time: both are checked
    with pytest.raises(InvalidGeometryError, match=r"centroid: expected a pair \(x, y\), got 'ab'"):
        orientation_landscape(SHAPES["square"], Curl(1.0), centroid="ab")
    with pytest.raises(InvalidFieldError, match="time: expected a number, got 't'"):
        orientation_landscape(SHAPES["square"], Curl(1.0), time="t")
