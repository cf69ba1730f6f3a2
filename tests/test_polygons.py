"""Distance integrals over polygons, the pivot point, and rotational symmetry.

Convex decomposition and Minkowski sums are tested with the C-obstacles they serve, in
``tests/test_uncertainty_cspace.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely import contains_xy
from shapely.geometry import Polygon

from fieldassembly import InvalidGeometryError, Part
from fieldassembly.geometry.polygons import hull_symmetry, pivot_point, radial_integrals, rotational_symmetry
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.fields.nonaffine import FunctionField, UnitRadial

SHAPES = reference_shapes()


def test_radial_integrals_match_gauss_quadrature():
    # FunctionField integrates by collapsed Gauss quadrature on a triangulation: independent of the
    # edge formulas; the point lies outside the part so the integrand is smooth
    part = SHAPES["T"]
    q = np.array([-0.4, 2.3])
    ints = radial_integrals(part.rings_local, q)

    def unit(x, y, t):
        r = np.hypot(x - q[0], y - q[1])
        return (x - q[0]) / r, (y - q[1]) / r

    def dist(x, y, t):
        return np.hypot(x - q[0], y - q[1]), np.zeros_like(x)

    pose = (0.0, 0.0, 0.0)
    assert np.allclose(FunctionField(unit, order=14).wrench(part, pose, 0.0).force_world, ints.direction, atol=1e-11)
    assert FunctionField(dist, order=14).wrench(part, pose, 0.0).force_world[0] == pytest.approx(ints.distance,
                                                                                              rel=1e-11)


def test_radial_integrals_of_the_unit_square_about_its_centre():
    # hand derivation: ∫|p| dA over [-1/2, 1/2]^2 is (sqrt 2 + ln(1 + sqrt 2)) / 6, and the unit vectors cancel
    square = [np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])]
    ints = radial_integrals(square, (0.0, 0.0))
    assert ints.distance == pytest.approx((math.sqrt(2) + math.log(1 + math.sqrt(2))) / 6, rel=1e-14)
    np.testing.assert_allclose(ints.direction, 0.0, atol=1e-15)


def test_unit_radial_wrench_matches_gauss_quadrature():
    part = SHAPES["dovetail"]
    pose = (0.3, -1.4, 0.8)  # field center outside the part
    fld = UnitRadial(1.3, center=(0.1, 0.2))

    def law(x, y, t):
        r = np.hypot(x - 0.1, y - 0.2)
        return -1.3 * (x - 0.1) / r, -1.3 * (y - 0.2) / r

    w, ref = fld.wrench(part, pose, 0.0), FunctionField(law, order=26).wrench(part, pose, 0.0)
    assert np.allclose(w.force_world, ref.force_world, atol=1e-12)
    assert w.torque == pytest.approx(ref.torque, abs=1e-12)


def grid_geometric_median(part: Part, h: float) -> np.ndarray:
    """Brute force: Weiszfeld's iteration for the geometric median of the part's grid cell centers.

    The grid of pitch ``h`` has cell edges on the part's vertex coordinates (multiples of ``h``), so the
    cells inside the part tile it exactly and the discrete median converges to the area's as h².
    """
    poly = Polygon(part.vertices_local, list(part.holes_local))
    x0, y0, x1, y1 = poly.bounds
    xs, ys = np.meshgrid(np.arange(x0 + h / 2, x1, h), np.arange(y0 + h / 2, y1, h))
    inside = contains_xy(poly, xs, ys)
    points = np.c_[xs[inside], ys[inside]]
    q = points.mean(axis=0)
    for _ in range(1000):
        w = 1.0 / np.maximum(np.hypot(*(points - q).T), 1e-12)
        q_next = (points * w[:, None]).sum(axis=0) / w.sum()
        if np.hypot(*(q_next - q)) < 1e-12:
            break
        q = q_next
    return q


@pytest.mark.parametrize("name", ["L", "T", "peg", "T_slot"])
def test_pivot_point_is_the_brute_force_geometric_median(name):
    # every vertex coordinate of these parts is a multiple of 0.004 (shapes.reference_shapes)
    part = SHAPES[name]
    pivot = pivot_point(part)
    assert np.hypot(*(pivot - grid_geometric_median(part, 0.004))) < 2e-5
    # the integral is strictly convex, so the pivot is where ∫ (p - q)/|p - q| dA vanishes
    np.testing.assert_allclose(radial_integrals(part.rings_local, pivot).direction, 0.0, atol=1e-9 * part.area)


def test_pivot_point_of_symmetric_parts():
    # by symmetry: a centrally symmetric part pivots at its centroid; the T (mirror symmetric about
    # x = 1) pivots on its axis, but above the centroid, towards the bar
    for name in ("rectangle", "square"):
        part = SHAPES[name]
        np.testing.assert_allclose(pivot_point(part), part.centroid, atol=1e-9)
    t = SHAPES["T"]
    pivot = pivot_point(t)
    assert pivot[0] == pytest.approx(1.0, abs=1e-9) and pivot[1] > t.centroid[1] + 0.02


@pytest.mark.parametrize("name, own, hull", [
    # hand counts: a rectangle turns onto itself every pi, a square every pi/2, an equilateral triangle
    # every 2 pi/3; the slot block, the T-slot block and the dovetail socket have rectangular hulls
    ("rectangle", 2, 2), ("square", 4, 4), ("triangle", 3, 3), ("L", 1, 1), ("T", 1, 1), ("peg", 1, 1),
    ("slot_block", 1, 2), ("T_slot", 1, 2), ("dovetail_socket", 1, 2), ("dovetail", 1, 1),
])
def test_rotational_symmetry_orders(name, own, hull):
    assert rotational_symmetry(SHAPES[name]) == own
    assert hull_symmetry(SHAPES[name]) == hull


def test_a_part_with_a_hole_keeps_the_symmetry_of_both():
    # a square with a centred square hole is 4-fold; with the hole off centre along x it is only mirror symmetric
    ring = [[0, 0], [4, 0], [4, 4], [0, 4]]
    centred = Part(ring, holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]])
    shifted = Part(ring, holes=[[[1.5, 1], [3.5, 1], [3.5, 3], [1.5, 3]]])
    assert rotational_symmetry(centred) == 4 and hull_symmetry(centred) == 4
    assert rotational_symmetry(shifted) == 1 and hull_symmetry(shifted) == 4


def test_bad_parts_are_refused():
    for call in (rotational_symmetry, hull_symmetry, pivot_point):
        with pytest.raises(InvalidGeometryError, match="expected a Part"):
            call("square")
