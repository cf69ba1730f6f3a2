"""Exact resultants of the affine fields, regions, profiles, sums and the quadrature fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from shapely.geometry import Polygon

from fieldassembly import InvalidFieldError, InvalidGeometryError, Part, Pose
from fieldassembly.physics.fields.affine import Affine, Curl, Elliptic, Push, Radial, RadialGravity
from fieldassembly.geometry.part import PartAtPose
from fieldassembly.physics.fields.base import FieldSum, resultant_floats
from fieldassembly.physics.fields.nonaffine import FunctionField, squeeze
from fieldassembly.physics.fields.profiles import Constant, FadeOut, UserProfile
from fieldassembly.physics.fields.regions import Box, ConvexRegion, HalfPlane, Intersection
from tests.conftest import random_star, star_polygon

poses = st.builds(Pose, st.floats(-6, 6), st.floats(-6, 6), st.floats(-math.pi, math.pi))


def reference_wrench(polygon, func, centroid, order=6):
    """Independent quadrature: GEOS clipping, constrained Delaunay triangles, Gauss rule via scipy."""
    force = np.zeros(2)
    torque = 0.0
    if polygon.is_empty or polygon.area == 0:
        return force, torque
    for tri in shapely.constrained_delaunay_triangles(polygon).geoms:
        p = np.asarray(tri.exterior.coords)[:3]
        if Polygon(p).area == 0:
            continue
        def integrand(v, u, comp):
            q = p[0] + u * (p[1] - p[0]) + v * (p[2] - p[0])
            f = np.asarray(func(np.array([q[0]]), np.array([q[1]])), dtype=float).ravel()
            r = q - centroid
            vals = (f[0], f[1], r[0] * f[1] - r[1] * f[0])
            return vals[comp]
        jac = abs((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]))
        for comp in range(3):
            val, _ = integrate.dblquad(lambda v, u: integrand(v, u, comp), 0, 1, 0, lambda u: 1 - u,
                                       epsabs=1e-13, epsrel=1e-12)
            if comp < 2:
                force[comp] += jac * val
            else:
                torque += jac * val
    return force, torque


def halfplane_polygon(normal, offset, size=100.0):
    n = np.asarray(normal, float) / np.hypot(*normal)
    off = offset / np.hypot(*normal)
    t = np.array([-n[1], n[0]])
    o = off * n
    return Polygon([o + size * t, o - size * t, o - size * t - size * n, o + size * t - size * n])


@settings(max_examples=60, deadline=None)
@given(random_star, poses, st.floats(0.1, 5.0))
def test_radial_field_has_zero_torque(verts, pose, beta):
    part = Part(verts)
    w = Radial(beta, center=(0.3, -0.2)).wrench(part, pose, 0.0)
    scale = beta * part.area * (1 + np.abs(part.centroid_world(pose)).max())
    assert abs(w.torque) <= 1e-12 * scale
    # eq. 7: F = -beta S (c - o)
    np.testing.assert_allclose(w.force_world, -beta * part.area * (part.centroid_world(pose) - [0.3, -0.2]),
                               atol=1e-12 * scale)


@settings(max_examples=60, deadline=None)
@given(random_star, st.floats(-math.pi, math.pi), st.floats(0.1, 5.0), st.floats(0.2, 5))
def test_curl_on_centered_part_has_zero_force_and_polar_torque(verts, theta, beta, rho):
    part = Part(verts, density=rho)
    center = (1.5, -2.0)
    pose = part.pose_from_centroid(center, theta)
    w = Curl(beta, center=center).wrench(part, pose, 0.0)
    assert np.abs(w.force_world).max() <= 1e-12 * beta * part.area * 5
    # eq. 12: T = beta I_z / rho = beta (Jxx + Jyy)
    assert w.torque == pytest.approx(beta * part.inertia / rho, rel=1e-12)


def test_curl_off_center_drift_matches_notes(l_part):
    # docs/notes.md: off-centre the torque is unchanged and F = beta S g rot90(c - o)
    beta, o = 0.8, np.array([0.5, -0.25])
    pose = Pose(1.0, 2.0, 0.3)
    w = Curl(beta, center=tuple(o), profile=FadeOut()).wrench(l_part, pose, 0.4)
    g = 1 - math.sin(0.4)
    d = l_part.centroid_world(pose) - o
    np.testing.assert_allclose(w.force_world, beta * l_part.area * g * np.array([-d[1], d[0]]), rtol=1e-13)
    assert w.torque == pytest.approx(g * beta * l_part.inertia, rel=1e-13)


@given(random_star, poses, st.floats(0.1, 3.0), st.floats(-math.pi, math.pi))
@settings(max_examples=40, deadline=None)
def test_push_has_no_torque_on_whole_part(verts, pose, gamma, angle):
    part = Part(verts)
    w = Push(gamma, angle).wrench(part, pose, 0.0)
    np.testing.assert_allclose(w.force_world, gamma * part.area * np.array([math.cos(angle), math.sin(angle)]),
                               rtol=1e-12, atol=1e-14 * gamma * part.area)
    assert abs(w.torque) <= 1e-12 * gamma * part.area * (1 + np.abs(part.centroid_world(pose)).max())


STRADDLE_CASES = [
    ("radial", Radial(1.3, center=(0.5, 0.2)), lambda x, y: (-1.3 * (x - 0.5), -1.3 * (y - 0.2))),
    ("curl", Curl(0.9, center=(-0.4, 0.1)), lambda x, y: (-0.9 * (y - 0.1), 0.9 * (x + 0.4))),
    ("push", Push(1.7, 0.6), lambda x, y: (1.7 * math.cos(0.6) + 0 * x, 1.7 * math.sin(0.6) + 0 * y)),
    ("elliptic", Elliptic(0.5, 2.0, center=(0.2, 0.0)), lambda x, y: (-0.5 * (x - 0.2), -2.0 * y)),
    ("radial gravity", RadialGravity(1.2, gravity=(0.1, -0.3), center=(0.5, 0.25)),
     lambda x, y: (-1.2 * (x - 0.5) + 0.1, -1.2 * (y - 0.25) - 0.3)),
    ("affine", Affine(np.array([[0.3, -1.1], [0.7, 0.2]]), np.array([0.4, -0.9])),
     lambda x, y: (0.3 * x - 1.1 * y + 0.4, 0.7 * x + 0.2 * y - 0.9)),
]


@pytest.mark.parametrize("name, fld, func", STRADDLE_CASES, ids=[c[0] for c in STRADDLE_CASES])
def test_straddling_resultant_matches_independent_quadrature(name, fld, func, l_part, holed_square):
    for part, pose in [(l_part, Pose(-1.2, -0.8, 0.5)), (holed_square, Pose(-2.3, -1.1, -0.3))]:
        normal, offset = (1.0, 0.25), 0.1
        confined = fld.within(HalfPlane(normal, offset))
        w = confined.wrench(part, pose, 0.0)
        clipped = part.polygon_world(pose).intersection(halfplane_polygon(normal, offset))
        assert 0 < clipped.area < part.area  # the part really straddles the boundary
        f_ref, t_ref = reference_wrench(clipped, func, part.centroid_world(pose))
        scale = np.abs(f_ref).max() + abs(t_ref)
        np.testing.assert_allclose(w.force_world, f_ref, rtol=1e-6, atol=1e-9 * scale)
        assert w.torque == pytest.approx(t_ref, rel=1e-6, abs=1e-9 * scale)


def test_box_and_convex_region_confinement(l_part):
    pose = Pose(-1.0, -1.0, 0.2)
    fld = Curl(1.0, center=(0.3, 0.3))
    func = lambda x, y: (-(y - 0.3), x - 0.3)
    cell = np.array([[-0.5, -0.5], [1.0, -0.2], [0.8, 1.5], [-0.7, 0.9]])
    for region, poly in [(Box(xmin=-0.2, xmax=0.9, ymin=-0.5, ymax=1.0), shapely.box(-0.2, -0.5, 0.9, 1.0)),
                         (ConvexRegion(cell), Polygon(cell))]:
        w = fld.within(region).wrench(l_part, pose, 0.0)
        f_ref, t_ref = reference_wrench(l_part.polygon_world(pose).intersection(poly), func,
                                        l_part.centroid_world(pose))
        np.testing.assert_allclose(w.force_world, f_ref, rtol=1e-6, atol=1e-12)
        assert w.torque == pytest.approx(t_ref, rel=1e-6)


def test_region_outside_gives_zero_and_inside_gives_whole(l_part):
    fld = Push(1.0, 0.0)
    assert fld.within(HalfPlane((1, 0), -10.0)).wrench(l_part, (0, 0, 0), 0).as_array().tolist() == [0, 0, 0]
    whole = fld.wrench(l_part, (0, 0, 0), 0).as_array()
    np.testing.assert_array_equal(fld.within(HalfPlane((1, 0), 10.0)).wrench(l_part, (0, 0, 0), 0).as_array(), whole)


def test_nested_within_intersects_regions(unit_square):
    fld = Push(1.0, 0.0).within(HalfPlane((1, 0), 0.5)).within(HalfPlane((-1, 0), -0.25))
    # only the strip 0.25 <= x <= 0.5 of the unit square is pushed
    assert fld.wrench(unit_square, (0, 0, 0), 0).force_world[0] == pytest.approx(0.25)


def test_squeeze_is_two_confined_constant_fields(unit_square):
    sq = squeeze(angle=0.0, magnitude=1.0, through=(0.0, 0.5))
    assert len(sq.fields) == 2
    # a part symmetric about the line feels no force
    w = sq.wrench(unit_square, (0, 0, 0), 0)
    np.testing.assert_allclose(w.as_array(), 0.0, atol=1e-15)
    # shifted up by 0.2: the area above the line (0.7) is pushed down, below (0.3) pushed up
    w = sq.wrench(unit_square, (0, 0.2, 0), 0)
    np.testing.assert_allclose(w.force_world, [0.0, -0.4], atol=1e-15)


def test_a_sum_of_fields_matches_quadrature_of_the_summed_densities(l_part):
    # three fields with their own profiles, one confined to a half plane the L straddles
    curl = Curl(0.7, center=(0.2, -0.1), profile=FadeOut())
    push = Push(0.5, 1.0, profile=FadeOut(t0=0.2, tau=2.0)).within(HalfPlane((1.0, 0.25), 0.1))
    radial = Radial(1.3, center=(0.5, 0.2))
    total = curl + push + radial
    t, pose = 0.3, Pose(-1.2, -0.8, 0.5)
    # reference: the densities written out by hand at t = 0.3, integrated by the independent GEOS +
    # Gauss quadrature above (the whole L for the curl and the radial field, its clipped piece for the
    # push); the resultant is linear in the density, so the reference integrals add
    g_curl, g_push = 1 - math.sin(t), 1 - math.sin((t - 0.2) / 2.0)
    whole = l_part.polygon_world(pose)
    clipped = whole.intersection(halfplane_polygon((1.0, 0.25), 0.1))
    assert 0 < clipped.area < whole.area
    c = l_part.centroid_world(pose)
    f1, t1 = reference_wrench(whole, lambda x, y: (-0.7 * g_curl * (y + 0.1) - 1.3 * (x - 0.5),
                                                   0.7 * g_curl * (x - 0.2) - 1.3 * (y - 0.2)), c)
    f2, t2 = reference_wrench(clipped, lambda x, y: (0.5 * g_push * math.cos(1.0) + 0 * x,
                                                     0.5 * g_push * math.sin(1.0) + 0 * y), c)
    w = total.wrench(l_part, pose, t)
    scale = np.abs(f1 + f2).max() + abs(t1 + t2)
    np.testing.assert_allclose(w.force_world, f1 + f2, rtol=1e-6, atol=1e-9 * scale)
    assert w.torque == pytest.approx(t1 + t2, rel=1e-6, abs=1e-9 * scale)
    # the density at a point, by hand: inside the half plane (x + 0.25 y <= 0.1, the side its normal
    # points away from) all three act, outside only the curl and the radial field
    p_in, p_out = np.array([-1.0, 0.0]), np.array([1.0, 0.0])

    def by_hand(p, pushed):
        return (np.array([-0.7 * g_curl * (p[1] + 0.1), 0.7 * g_curl * (p[0] - 0.2)]) - 1.3 * (p - [0.5, 0.2])
                + pushed * 0.5 * g_push * np.array([math.cos(1.0), math.sin(1.0)]))

    np.testing.assert_allclose(total.force_density(np.array([p_in, p_out]), t),
                               [by_hand(p_in, 1.0), by_hand(p_out, 0.0)], rtol=1e-14, atol=1e-15)
    # kinks of the time profiles: FadeOut(t0, tau) is on over [t0, t0 + tau pi/2]; Constant has none
    assert total.breakpoints() == (0.0, 0.2, math.pi / 2, 0.2 + math.pi)


def test_radial_gravity_is_a_radial_field_about_its_shifted_equilibrium(l_part):
    beta, g, o = 1.2, np.array([0.0, -0.3]), np.array([0.5, 0.25])
    rg = RadialGravity(beta=beta, gravity=tuple(g), center=tuple(o))
    # hand derivation: -beta (p - o) + g = -beta (p - p*) with p* = o + g / beta, a radial field about
    # p*; by eq. 7 a part centred on p* feels no force and, wherever it is, no torque
    equilibrium = o + g / beta
    w = rg.wrench(l_part, l_part.pose_from_centroid(tuple(equilibrium), 0.7), 0.0)
    np.testing.assert_allclose(w.as_array(), 0.0, atol=1e-14)
    # elsewhere F = -beta S (c - p*). The L (conftest): area 3 + 2 = 5, centroid (1.1, 1.1) in its
    # frame ((3 (1.5, 0.5) + 2 (0.5, 2)) / 5), so at pose (0.4, 0.1, 0.2) it is at (0.4, 0.1) + R(0.2) (1.1, 1.1)
    cs, sn = math.cos(0.2), math.sin(0.2)
    c = np.array([0.4 + 1.1 * cs - 1.1 * sn, 0.1 + 1.1 * sn + 1.1 * cs])
    w = rg.wrench(l_part, Pose(0.4, 0.1, 0.2), 0.0)
    np.testing.assert_allclose(w.force_world, -beta * 5.0 * (c - equilibrium), rtol=1e-13)
    assert abs(w.torque) <= 1e-13 * beta * 5.0


def test_fadeout_profile_values_and_integral():
    p = FadeOut(t0=1.0, tau=2.0)
    assert p(0.5) == 0.0 and p(1.0) == 1.0
    assert p(1.0 + math.pi) == pytest.approx(0.0, abs=1e-15)
    assert p(1.0 + 2.0 * 0.5) == pytest.approx(1 - math.sin(0.5))
    # docs/notes.md: G = tau (pi/2 - 1); independent check by quadrature
    ref, _ = integrate.quad(lambda t: 1 - math.sin((t - 1.0) / 2.0), 1.0, 1.0 + math.pi)
    assert p.integral == pytest.approx(ref, rel=1e-13)
    assert p.integral == pytest.approx(2.0 * (math.pi / 2 - 1), rel=1e-15)
    assert p.breakpoints == (1.0, 1.0 + math.pi)


def test_user_profile_integral():
    p = UserProfile(lambda t: t * (2 - t), support=(0.0, 2.0))
    assert p.integral == pytest.approx(4.0 / 3.0, rel=1e-12)  # hand derivation: ∫0^2 t(2-t) dt = 4/3
    assert p(3.0) == 0.0 and p(1.0) == 1.0
    assert Constant(2.0)(np.array([0.0, 5.0])).tolist() == [2.0, 2.0]


def test_function_field_matches_exact_affine_path(l_part, holed_square):
    fld = Affine(np.array([[0.3, -1.1], [0.7, 0.2]]), np.array([0.4, -0.9]))
    func = lambda x, y, t: (0.3 * x - 1.1 * y + 0.4, 0.7 * x + 0.2 * y - 0.9)
    region = HalfPlane((1.0, 0.25), 0.1)
    for part, pose in [(l_part, Pose(-1.2, -0.8, 0.5)), (holed_square, Pose(-2.3, -1.1, -0.3))]:
        for confine in (False, True):
            exact = fld.within(region) if confine else fld
            generic = FunctionField(func, order=2, region=region if confine else None)
            # order 2 is exact for the quadratic torque integrand: agreement to rounding
            np.testing.assert_allclose(generic.wrench(part, pose, 0).as_array(),
                                       exact.wrench(part, pose, 0).as_array(), rtol=1e-12, atol=1e-12)


def test_function_field_converges_for_a_smooth_nonlinear_law(l_part):
    func = lambda x, y, t: (np.sin(x) * np.cos(2 * y), np.exp(-0.3 * x * y))
    pose = Pose(-1.0, -0.5, 0.3)
    f_ref, t_ref = reference_wrench(l_part.polygon_world(pose), lambda x, y: func(x, y, 0), l_part.centroid_world(pose))
    errors = []
    for order in (1, 2, 3, 5, 8):
        w = FunctionField(func, order=order).wrench(l_part, pose, 0)
        errors.append(np.abs(np.append(w.force_world - f_ref, w.torque - t_ref)).max())
    assert errors[-1] < 1e-9
    assert all(later < earlier for earlier, later in zip(errors, errors[1:4]))


def test_force_density_is_masked_by_region():
    fld = Push(2.0, 0.0).within(HalfPlane((1, 0), 0.0))
    vals = fld.force_density(np.array([[-1.0, 0.0], [1.0, 0.0]]), 0.0)
    np.testing.assert_array_equal(vals, [[2.0, 0.0], [0.0, 0.0]])


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: FadeOut(tau=0.0), "FadeOut.tau: expected > 0, got 0.0"),
        (lambda: Radial(beta=float("nan")), "Radial.beta: expected a finite number"),
        (lambda: Curl(1.0, center=(0.0,)), "Curl.center: expected a pair"),
        (lambda: HalfPlane(normal=(0.0, 0.0)), "HalfPlane.normal: expected a non-zero"),
        (lambda: Box(xmin=1.0, xmax=0.0), "expected xmin < xmax"),
        (lambda: ConvexRegion(np.array([[0, 0], [2, 0], [1, 0.2], [1, 2]])), "not convex"),
        (lambda: Push(1.0, 0.0, profile="fast"), "profile: expected a Profile"),
        (lambda: FunctionField(lambda x, y, t: (x, y), order=0), "order: expected an integer in [1, 30]"),
        (lambda: UserProfile(lambda t: 1.0, support=(2.0, 1.0)), "expected lo < hi"),
        (lambda: Push(1.0).within("left"), "within: expected a Region"),
        (lambda: ConvexRegion("abc"), "ConvexRegion.vertices: expected >= 3 finite [x, y] pairs, got 'abc'"),
        (lambda: UserProfile(lambda t: 1.0, support=("a", 1.0)), "UserProfile.support: expected two times"),
        (lambda: UserProfile(lambda t: 1.0, support=(0.0, 1.0), breakpoints=("b",)),
         "UserProfile.breakpoints: expected times, got"),
        (lambda: UserProfile(lambda t: "high", support=(0.0, 1.0))(0.5),
         "UserProfile.func: expected a number from func(0.5), got 'high'"),
        (lambda: squeeze(angle="up"), "squeeze.angle: expected a number, got 'up'"),
        (lambda: squeeze(angle=0.0, through=(1.0,)), "squeeze.through: expected a pair"),
        (lambda: Push(1.0).force_density("ab", 0.0), "points_world: expected (..., 2) numbers, got 'ab'"),
        (lambda: Push(1.0, profile=FadeOut()).wrench(Part([[0, 0], [1, 0], [0, 1]]), (0, 0, 0), "t"),
         "time: expected a number or an array of numbers, got 't'"),
        (lambda: Radial(1.0).force_density(np.zeros((4, 3)), 0.0),
         "expected an array of shape (..., 2), got shape (4, 3)"),
        (lambda: FunctionField(lambda x, y, t: (x,)).wrench(Part([[0, 0], [1, 0], [0, 1]]), (0, 0, 0), 0.0),
         "FunctionField.func: expected (fx, fy)"),
        (lambda: FunctionField(lambda x, y, t: (x[:2], y)).force_density(np.zeros((5, 2)), 0.0),
         "of the points' shape (5,), got"),
    ],
)
def test_bad_field_input_is_rejected(build, words):
    with pytest.raises(InvalidFieldError) as info:
        build()
    assert words in str(info.value)


# ----------------------------------------------------------------------------------------------
# The float fast path of the resultant against an independent reference
# ----------------------------------------------------------------------------------------------

def midpoint_rule_wrench(shape, density, centroid):
    """Independent reference: GEOS pieces, constrained Delaunay triangles, the edge-midpoint rule.

    The midpoint rule is exact on a triangle for integrands of degree 2; an affine field's force
    (degree 1) and torque ``r × f`` (degree 2) are, so the only error left is rounding.
    """
    force, torque = np.zeros(2), 0.0
    for piece in shapely.get_parts(shape):
        if not isinstance(piece, Polygon) or piece.area == 0.0:
            continue
        for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(piece)):
            p = np.asarray(tri.exterior.coords)[:3]
            area = abs((p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[2, 0] - p[0, 0]) * (p[1, 1] - p[0, 1])) / 2
            mids = (p + np.roll(p, -1, axis=0)) / 2
            f = np.array([density(q) for q in mids])
            r = mids - centroid
            force += area / 3 * f.sum(axis=0)
            torque += area / 3 * float(np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]))
    return force, torque


# (field without a region, its force density written out, the time); the curl's FadeOut is 1 - sin(0.3)
LAWS = [
    (Radial(1.3, center=(0.5, 0.2)), lambda q: -1.3 * (q - [0.5, 0.2])),
    (Curl(0.9, center=(-0.4, 0.1), profile=FadeOut()),
     lambda q: (1 - math.sin(0.3)) * 0.9 * np.array([-(q[1] - 0.1), q[0] + 0.4])),
    (Push(1.7, 0.6), lambda q: 1.7 * np.array([math.cos(0.6), math.sin(0.6)])),
    (Radial(0.4, center=(1.0, -0.5)) + Push(1.1, -2.0),
     lambda q: -0.4 * (q - [1.0, -0.5]) + 1.1 * np.array([math.cos(-2.0), math.sin(-2.0)])),
    (Affine(np.array([[0.3, -1.1], [0.7, 0.2]]), np.array([0.4, -0.9])),
     lambda q: np.array([[0.3, -1.1], [0.7, 0.2]]) @ q + [0.4, -0.9]),
]
# a corridor cut into convex pieces and split by the dividing line x = 0, as the planner builds a dock
CORRIDOR = [np.array([[-4.0, -1.2], [1.5, -1.2], [1.5, 1.2], [-4.0, 1.2]]),
            np.array([[1.5, -0.6], [2.8, -0.6], [2.8, 0.6], [1.5, 0.6]])]
SIDES = [(HalfPlane((1.0, 0.0), 0.0), shapely.box(-50, -50, 0, 50)),
         (HalfPlane((-1.0, 0.0), 0.0), shapely.box(0, -50, 50, 50))]


def confined(kind: int, field, anchor, normal):
    """A region of the given kind through ``anchor``, as (field confined to it, the region in GEOS)."""
    offset = float(normal @ anchor)
    if kind == 0:
        return field.within(HalfPlane(tuple(normal), offset)), halfplane_polygon(normal, offset)
    if kind == 1:
        box = Box(xmin=anchor[0] - 1.0, xmax=anchor[0] + 0.6, ymin=anchor[1] - 0.7, ymax=anchor[1] + 1.3)
        return field.within(box), shapely.box(box.xmin, box.ymin, box.xmax, box.ymax)
    cell = star_polygon([1.8] * 6, phase=0.4) * [1.0, 0.6] + anchor
    if kind == 2:
        return field.within(ConvexRegion(cell)), Polygon(cell)
    region = Intersection((ConvexRegion(cell), HalfPlane(tuple(normal), offset)))
    return field.within(region), Polygon(cell).intersection(halfplane_polygon(normal, offset))


PARTS = st.one_of(random_star.map(Part), st.sampled_from([
    Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], name="L"),
    Part([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]], name="holed")]))


@settings(max_examples=150, deadline=None)
@given(PARTS, st.sampled_from(range(len(LAWS))), st.sampled_from(range(5)),
       st.tuples(st.floats(-3, 3), st.floats(-2, 2)), st.floats(-math.pi, math.pi),
       st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)), st.floats(-math.pi, math.pi))
def test_fast_resultant_matches_geos_pieces_and_midpoint_rule(part, law, kind, anchor, angle, offset, theta):
    """Whole, straddling and outside parts; half planes, boxes, convex cells, their intersections, and docks.

    Tolerance 1e-10 of the wrench the same laws exert on the whole part: both sides are exact up to
    rounding (observed ~1e-14), and a piece lost or counted twice would be off by its share of the
    part, far above 1e-10. A wrench error of 1e-10 moves a trial's final pose by ~1e-10 of its travel,
    far below a tenth of the 1e-3 assembly tolerance it protects.
    """
    field, density = LAWS[law]
    anchor = np.asarray(anchor)
    normal = np.array([math.cos(angle), math.sin(angle)])
    if kind < 4:
        fld, shape = confined(kind, field, anchor, normal)
        pieces = [(shape, density)]
    else:       # the dock: the law on every corridor piece, on both sides of the dividing line
        fld = FieldSum(tuple(field.within(Intersection((ConvexRegion(cell), side)))
                             for side, _ in SIDES for cell in CORRIDOR))
        pieces = [(Polygon(cell).intersection(box), density) for _, box in SIDES for cell in CORRIDOR]
    pose = part.pose_from_centroid(anchor + np.asarray(offset) * part.radius, theta)
    polygon = part.polygon_world(pose)
    c = part.centroid_world(pose)
    f_ref, t_ref = np.zeros(2), 0.0
    for shape, dens in pieces:
        f, t = midpoint_rule_wrench(polygon.intersection(shape), dens, c)
        f_ref, t_ref = f_ref + f, t_ref + t
    f_whole, t_whole = midpoint_rule_wrench(polygon, density, c)
    scale = np.abs(f_whole).max() + abs(t_whole) / part.radius + 1e-300
    w = fld.wrench(part, pose, 0.3)
    floats = resultant_floats(fld, part, pose.x, pose.y, pose.theta, 0.3)
    for force, torque in ((w.force_world, w.torque), (floats[:2], floats[2])):
        assert np.abs(np.asarray(force) - f_ref).max() <= 1e-10 * scale
        assert abs(torque - t_ref) <= 1e-10 * scale * part.radius


def test_dock_on_both_sides_of_the_line_is_the_dock_on_the_corridor(l_part):
    # the two sides' pieces tile the corridor piece (the line has no area): one law, one region
    dock = Radial(0.5, center=(1.0, 0.0), profile=Constant(1.0, start=2.0))
    both = FieldSum(tuple(dock.within(Intersection((ConvexRegion(CORRIDOR[0]), side))) for side, _ in SIDES))
    pose = l_part.pose_from_centroid((0.1, 0.0), 0.2)        # straddles x = 0 inside the first piece
    one = dock.within(ConvexRegion(CORRIDOR[0]))
    np.testing.assert_allclose(both.wrench(l_part, pose, 3.0).as_array(), one.wrench(l_part, pose, 3.0).as_array(),
                               rtol=1e-13, atol=1e-13)
    assert both.wrench(l_part, pose, 1.0).as_array().tolist() == [0.0, 0.0, 0.0]   # before the profile starts
    # and as the planner nests them, one FieldSum per side
    nested = FieldSum(tuple(FieldSum((dock.within(Intersection((ConvexRegion(CORRIDOR[0]), side))),))
                            for side, _ in SIDES))
    np.testing.assert_allclose(nested.wrench(l_part, pose, 3.0).as_array(), one.wrench(l_part, pose, 3.0).as_array(),
                               rtol=1e-13, atol=1e-13)


def test_opposite_sides_of_two_lines_are_not_one_region(unit_square):
    # x <= 0 and x >= 0.25 leave a gap: the unit square on [-0.5, 0.5] is pushed on 0.5 + 0.25 of its area
    gap = FieldSum((Push(1.0, 0.0).within(HalfPlane((1.0, 0.0), 0.0)), Push(1.0, 0.0).within(HalfPlane((-1.0, 0.0), -0.25))))
    np.testing.assert_allclose(gap.wrench(unit_square, (-0.5, 0.0, 0.0), 0.0).force_world, [0.75, 0.0], atol=1e-15)


def test_sum_keeps_a_subclass_resultant_and_a_quadrature_field(l_part):
    class Doubled(Push):
        def wrench(self, part, pose, time):
            return super().wrench(part, pose, time).scaled(2.0)

    generic = FunctionField(lambda x, y, t: (0 * x + 1.0, 0 * y), order=1)
    total = FieldSum((Doubled(1.0, 0.0), generic))
    pose = Pose(0.3, -0.2, 0.4)
    # Push 1 along x doubled, plus a unit field along x: 3 S along x, no torque (hand derivation)
    np.testing.assert_allclose(total.wrench(l_part, pose, 0.0).force_world, [3 * l_part.area, 0.0], atol=1e-12)
    np.testing.assert_allclose(resultant_floats(total, l_part, 0.3, -0.2, 0.4, 0.0)[:2], [3 * l_part.area, 0.0],
                               atol=1e-12)


def test_resultant_floats_rejects_a_non_finite_pose(l_part):
    with pytest.raises(InvalidGeometryError) as info:
        resultant_floats(Radial(1.0), l_part, float("nan"), 0.0, 0.0, 0.0)
    assert "pose.x" in str(info.value)


def test_fields_with_their_plans_survive_pickling(l_part):
    import pickle

    dock = FieldSum(tuple(Radial(0.5).within(Intersection((ConvexRegion(cell), side)))
                          for side, _ in SIDES for cell in CORRIDOR))
    pose = l_part.pose_from_centroid((0.1, 0.0), 0.2)
    before = dock.wrench(l_part, pose, 0.0).as_array()       # builds and caches the evaluation plan
    again = pickle.loads(pickle.dumps(dock))
    assert again.wrench(l_part, pose, 0.0).as_array().tolist() == before.tolist()


@pytest.mark.parametrize("profile", [Constant(2.0, start=1.0), FadeOut(t0=0.5, tau=2.0),
                                     UserProfile(lambda t: t * (2 - t), support=(0.0, 2.0))])
def test_profile_value_at_is_its_value(profile):
    times = np.concatenate([np.linspace(-1.0, 5.0, 601), list(profile.breakpoints)])
    assert [profile.value_at(float(t)) for t in times] == [float(profile(t)) for t in times]


@pytest.mark.parametrize("example", ["peg_in_hole", "t_slot", "l_in_notch", "asymmetric_pair", "dovetail"])
def test_the_compiled_resultant_equals_the_python_one_bit_for_bit(example):
    """Every stage field of a flush example (centering, curl, pushes, the dock in its corridor pieces), on both parts
    at 200 poses about their targets each (most straddling a line in the final push): the compiled plan
    (physics/fields/compiled.py) gives the Python path's floats exactly, since it does the same arithmetic."""
    from fieldassembly.assembly.planning import plan_assembly
    from fieldassembly.io.scenario import load_example
    from fieldassembly.physics.fields.compiled import compile_plan

    scenario = load_example(example)
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    rng = np.random.default_rng(5)
    clipped = 0
    for stage in plan.stages:
        fld = stage.world_field()
        compiled = compile_plan(fld)
        assert compiled is not None
        for role in ("inserting", "inserted"):
            part, target = problem.part(role), plan.targets[role]
            for _ in range(200):
                x, y = target.x + rng.normal(0, 0.5), target.y + rng.normal(0, 0.3)
                theta, t = target.theta + rng.normal(0, 0.05), rng.uniform(0, float(np.max(stage.duration)))
                want = resultant_floats(fld, part, x, y, theta, t)
                assert compiled.evaluate(part, x, y, theta, t) == want
                at = PartAtPose(part, x, y, theta)
                clipped += any(isinstance(p, tuple) and p[0] > 0 for p in
                               (leaf._piece(at) for leaf in compiled_leaves(fld)))
    assert clipped > 50      # the straddling pieces were exercised


def compiled_leaves(fld):
    root = fld._evaluation_plan
    return getattr(root, "children", (root,))


def test_a_field_with_a_non_affine_leaf_is_not_compiled():
    from fieldassembly.physics.fields.compiled import compile_plan, fast_resultant

    part = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    fld = Radial(1.0) + FunctionField(lambda x, y, t: (0.1 * x, 0.0 * y))
    assert compile_plan(fld) is None
    assert fast_resultant(fld)(part, 0.2, 0.1, 0.3, 0.0) == resultant_floats(fld, part, 0.2, 0.1, 0.3, 0.0)
