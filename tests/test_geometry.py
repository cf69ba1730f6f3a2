"""Part validation, exact mass properties, pose transforms and clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from fieldassembly import InvalidGeometryError, Part, Pose
from fieldassembly.geometry.clipping import clip_rings_convex, clip_rings_halfplane
from fieldassembly.geometry.moments import rings_moments
from tests.conftest import random_star


def test_rectangle_mass_properties():
    # hand derivation: a x b rectangle, J = diag(a^3 b / 12, a b^3 / 12), I_z = rho a b (a^2 + b^2) / 12
    a, b, rho = 3.0, 1.5, 2.0
    part = Part([[0, 0], [a, 0], [a, b], [0, b]], density=rho)
    assert part.area == pytest.approx(a * b, rel=1e-15)
    np.testing.assert_allclose(part.centroid, [a / 2, b / 2], rtol=1e-15)
    np.testing.assert_allclose(part.second_moments, np.diag([a**3 * b / 12, a * b**3 / 12]), atol=1e-14)
    assert part.mass == pytest.approx(rho * a * b, rel=1e-15)
    assert part.inertia == pytest.approx(rho * a * b * (a * a + b * b) / 12, rel=1e-14)


def test_triangle_mass_properties(triangle):
    # hand derivation for legs 3 (x) and 2 (y): S = 3, c = (1, 2/3),
    # Jxx = 4.5 - 3 = 1.5, Jyy = 2 - 4/3 = 2/3, Jxy = 1.5 - 2 = -0.5 (= -b^2 h^2 / 72)
    assert triangle.area == pytest.approx(3.0)
    np.testing.assert_allclose(triangle.centroid, [1.0, 2.0 / 3.0], rtol=1e-14)
    np.testing.assert_allclose(triangle.second_moments, [[1.5, -0.5], [-0.5, 2.0 / 3.0]], atol=1e-14)


def test_l_mass_properties(l_part):
    # hand derivation: bars 3x1 (c = (1.5, 0.5)) and 1x2 (c = (0.5, 2)); parallel-axis theorem
    assert l_part.area == pytest.approx(5.0)
    np.testing.assert_allclose(l_part.centroid, [1.1, 1.1], rtol=1e-14)
    jxx = (27 / 12 + 3 * 0.4**2) + (2 / 12 + 2 * 0.6**2)
    np.testing.assert_allclose(l_part.second_moments, [[jxx, -1.8], [-1.8, jxx]], atol=1e-13)
    assert l_part.inertia == pytest.approx(2 * jxx)


def test_square_with_hole_mass_properties(holed_square):
    # hand derivation: (4^4 - 2^4) / 12 = 20 about each axis, area 16 - 4
    assert holed_square.area == pytest.approx(12.0)
    np.testing.assert_allclose(holed_square.centroid, [2.0, 2.0], atol=1e-14)
    np.testing.assert_allclose(holed_square.second_moments, np.diag([20.0, 20.0]), atol=1e-13)
    assert holed_square.inertia == pytest.approx(40.0)


def test_orientation_is_normalized():
    cw = [[0, 0], [0, 1], [2, 1], [2, 0]]
    part = Part(cw, holes=[[[0.5, 0.25], [1.5, 0.25], [1.5, 0.75], [0.5, 0.75]][::-1]])
    assert shapely.is_ccw(shapely.linearrings(part.vertices_local))
    assert all(shapely.is_ccw(shapely.linearrings(h)) for h in part.holes_local)
    assert part.area == pytest.approx(2.0 - 0.5)


def test_closed_ring_is_accepted():
    part = Part([[0, 0], [1, 0], [1, 1], [0, 0]])
    assert len(part.vertices_local) == 3


@settings(max_examples=60, deadline=None)
@given(random_star, st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(0.2, 5))
def test_mass_properties_invariant_under_rigid_motion(verts, x, y, theta, rho):
    part = Part(verts, density=rho)
    pose = Pose(x, y, theta)
    moved = Part(pose.to_world(verts), density=rho)
    assert moved.area == pytest.approx(part.area, rel=1e-12)
    assert moved.inertia == pytest.approx(part.inertia, rel=1e-10)
    np.testing.assert_allclose(moved.centroid, pose.to_world(part.centroid[None])[0], atol=1e-11)
    np.testing.assert_allclose(moved.second_moments, part.second_moments_world(theta), atol=1e-10)
    # independent reference: GEOS area and centroid
    poly = Polygon(verts)
    assert part.area == pytest.approx(poly.area, rel=1e-12)
    np.testing.assert_allclose(part.centroid, np.asarray(poly.centroid.coords)[0], atol=1e-12)


def test_pose_round_trip_and_compose():
    a = Pose(1.0, -2.0, 0.7)
    b = Pose(0.5, 0.25, -1.2)
    pts = np.array([[0.3, 0.4], [-1.0, 2.0]])
    np.testing.assert_allclose(a.to_local(a.to_world(pts)), pts, atol=1e-15)
    np.testing.assert_allclose(a.compose(b).to_world(pts), a.to_world(b.to_world(pts)), atol=1e-14)
    np.testing.assert_allclose(a.compose(a.inverse()).as_array(), [0, 0, 0], atol=1e-15)


def test_halfplane_clip_matches_shapely(l_part):
    pose = Pose(-1.0, -1.0, 0.4)
    rings = l_part.rings_world(pose)
    for normal, offset in [((1.0, 0.0), 0.0), ((0.6, 0.8), 0.3), ((-1.0, 0.2), 0.1)]:
        n = np.asarray(normal) / np.hypot(*normal)
        off = offset / np.hypot(*normal)
        clipped = rings_moments(clip_rings_halfplane(rings, n, off))
        # independent reference: GEOS intersection with a huge polygon for the half-plane
        t = np.array([-n[1], n[0]])
        big = Polygon([off * n + 100 * t, off * n - 100 * t, off * n - 100 * t - 100 * n, off * n + 100 * t - 100 * n])
        ref = l_part.polygon_world(pose).intersection(big)
        assert clipped.area == pytest.approx(ref.area, rel=1e-12)
        np.testing.assert_allclose(clipped.centroid, np.asarray(ref.centroid.coords)[0], atol=1e-12)


def test_nonconvex_clip_with_several_pieces_has_exact_moments():
    # a U opening upward, clipped above y = 1.5, leaves two separate prongs
    u = Part([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]])
    m = rings_moments(clip_rings_halfplane(u.rings_local, np.array([0.0, -1.0]), -1.5))
    ref = Polygon(u.vertices_local).intersection(box(-1, 1.5, 4, 4))
    assert m.area == pytest.approx(ref.area, rel=1e-14)  # two 1 x 1.5 prongs
    np.testing.assert_allclose(m.centroid, np.asarray(ref.centroid.coords)[0], atol=1e-14)
    # hand derivation: each prong 1 x 1.5 centred at x = 0.5 and 2.5, y = 2.25
    jxx = 2 * (1.5 / 12 + 1.5 * 1.0**2)
    jyy = 2 * (1.0 * 1.5**3 / 12)
    np.testing.assert_allclose(m.second_moments, np.diag([jxx, jyy]), atol=1e-13)


def test_convex_cell_clip_with_hole(holed_square):
    cell = np.array([[0.5, 0.5], [2.5, 0.5], [2.5, 2.5], [0.5, 2.5]])
    m = rings_moments(clip_rings_convex(holed_square.rings_local, cell))
    ref = Polygon(holed_square.vertices_local, list(holed_square.holes_local)).intersection(Polygon(cell))
    assert m.area == pytest.approx(ref.area, rel=1e-14)
    np.testing.assert_allclose(m.centroid, np.asarray(ref.centroid.coords)[0], atol=1e-14)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(vertices=[[0, 0], [1, 0]]), "at least 3 vertices, got 2"),
        (dict(vertices=[[0, 0], [1, float("nan")], [0, 1]]), "vertex 1 has a non-finite"),
        (dict(vertices=[[0, 0], [1, 1], [1, 0], [0, 1]]), "self-intersects at (0.5, 0.5)"),
        (dict(vertices=[[0, 0], [1, 1], [2, 2]]), "zero area"),
        (dict(vertices=[[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[5, 5], [6, 5], [6, 6]]]), "hole lies outside the shell"),
        (dict(vertices=[[0, 0], [1, 0], [0, 1]], density=0.0), "density: expected a finite number > 0"),
        (dict(vertices=[[0, 0], [1, 0], [0, 1]], density=-2.0), "density: expected a finite number > 0"),
        (dict(vertices="abc"), "expected a list of [x, y] pairs"),
    ],
)
def test_bad_geometry_is_rejected(kwargs, words):
    with pytest.raises(InvalidGeometryError) as info:
        Part(name="peg", **kwargs)
    assert words in str(info.value)
    assert "part 'peg'" in str(info.value)


def test_bad_pose_is_rejected():
    with pytest.raises(InvalidGeometryError, match="pose.theta: expected a finite number"):
        Pose(0.0, 0.0, float("inf"))
    with pytest.raises(InvalidGeometryError, match=r"expected \(x, y, theta\), got 2"):
        Pose.coerce([1.0, 2.0])
    with pytest.raises(InvalidGeometryError, match=r"pose: expected a Pose or \(x, y, theta\) numbers, got 'abc'"):
        Pose.coerce("abc")
    with pytest.raises(InvalidGeometryError, match=r"points_local: expected an array of shape \(\.\.\., 2\), got "
                                                   r"shape \(3, 3\)"):
        Pose(0.0, 0.0, 0.0).to_world(np.zeros((3, 3)))
    with pytest.raises(InvalidGeometryError, match=r"points_world: expected \(\.\.\., 2\) numbers, got 'ab'"):
        Pose(0.0, 0.0, 0.0).to_local("ab")
    # a centroid is a pair: one number is not broadcast to both coordinates
    square = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    with pytest.raises(InvalidGeometryError, match=r"centroid_world: expected a pair \(x, y\), got a list of 1 item"):
        square.pose_from_centroid((1,), 0.0)
    with pytest.raises(InvalidGeometryError, match="theta: expected a number, got 'up'"):
        square.pose_from_centroid((1, 2), "up")
