"""C-space of the final push: enlarged robot, Minkowski sums, C-obstacle, goal region and kernel."""

from __future__ import annotations

import math

import numpy as np
import pyclipper
import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon, box

from fieldassembly import Part, Pose, UncertaintyError
from fieldassembly.geometry.polygons import convex_decomposition, minkowski_sum, minkowski_sum_convex
from fieldassembly.studies.uncertainty import (
    UncertaintyModel,
    build_cspace,
    c_obstacle,
    classify_assembly,
    enlarge_robot,
    erode,
    goal_kernel,
    paper_box,
    robot_polygon,
    size_difference_rate,
)
from tests.conftest import random_star, star_polygon

FAST = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def rectangle(w: float, h: float, name: str = "rect") -> Part:
    return Part([[0, 0], [w, 0], [w, h], [0, h]], name=name)


# ----------------------------------------------------------------------------------------------
# Independent references
# ----------------------------------------------------------------------------------------------


def hull_ring(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull by scipy (qhull), independent of the package's code."""
    hull = ConvexHull(points)
    return points[hull.vertices]


def mixed_area(k: np.ndarray, l: np.ndarray) -> float:
    """V(K, L) = 1/2 sum over edges e of L of h_K(u_e) |e| (support function of K, outward normals of L)."""
    total = 0.0
    for a, b in zip(l, np.roll(l, -1, axis=0)):
        e = b - a
        length = float(np.hypot(*e))
        u = np.array([e[1], -e[0]]) / length
        total += float(np.max(k @ u)) * length
    return 0.5 * total


def shoelace(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def brute_force_sum(pieces_a, pieces_b) -> shapely.Geometry:
    """Union over convex-piece pairs of the hull of the pairwise vertex sums (acceptance 2).

    The union is taken on a 1e-12 grid: many hulls share edges exactly (star polygons with common
    vertex directions), and GEOS's floating union can then drop a piece (measured: 12.56 instead of
    13.08 for the example below, which pyclipper and a convex-hull union both give as 13.08).
    """
    sums = []
    for pa in pieces_a:
        for pb in pieces_b:
            pts = (pa[:, None, :] + pb[None, :, :]).reshape(-1, 2)
            sums.append(Polygon(hull_ring(pts)))
    return shapely.union_all(sums, grid_size=1e-12)


def fan(ring: np.ndarray) -> list[np.ndarray]:
    """Triangles from the origin: a decomposition of a polygon star-shaped about the origin."""
    return [np.array([[0.0, 0.0], a, b]) for a, b in zip(ring, np.roll(ring, -1, axis=0))]


def clipper_sum_area(a: np.ndarray, b: np.ndarray, scale: float = 2.0 ** 30) -> float:
    """Area of a ⊕ b by pyclipper: the swept boundary united with both translated copies (docs/notes.md)."""
    pa = pyclipper.scale_to_clipper(a.tolist(), scale)
    pb = pyclipper.scale_to_clipper(b.tolist(), scale)
    swept = pyclipper.MinkowskiSum(pb, pa, True)
    pc = pyclipper.Pyclipper()
    pc.AddPaths(swept, pyclipper.PT_SUBJECT, True)
    pc.AddPath([[x + pb[0][0], y + pb[0][1]] for x, y in pa], pyclipper.PT_SUBJECT, True)
    pc.AddPath([[x + pa[0][0], y + pa[0][1]] for x, y in pb], pyclipper.PT_SUBJECT, True)
    solution = pc.Execute(pyclipper.CT_UNION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return sum(pyclipper.Area(p) for p in solution) / scale / scale


convex_points = st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=3, max_size=9).map(np.array)


def _convex(points: np.ndarray) -> np.ndarray | None:
    try:
        ring = hull_ring(points)
    except Exception:
        return None
    return ring if shoelace(ring) > 0.05 else None


# ----------------------------------------------------------------------------------------------
# Acceptance 1: rectangles and convex pairs
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("a, b, c, d", [(3.0, 2.0, 1.5, 0.5), (1.0, 1.0, 1.0, 1.0), (4.0, 0.3, 0.2, 2.5)])
def test_rectangle_c_obstacle_area_is_exact(a, b, c, d):
    robot = robot_polygon(rectangle(c, d), 0.0)
    cobs = c_obstacle(box(0, 0, a, b), robot)
    # hand derivation: the sum of two axis-aligned boxes is the box of summed sides
    assert cobs.area == pytest.approx((a + c) * (b + d), rel=1e-14)
    assert cobs.bounds == pytest.approx((-c / 2, -d / 2, a + c / 2, b + d / 2), abs=1e-14)


def test_rectangle_c_obstacle_from_build_cspace_turned_with_the_pair():
    a, b, c, d = 3.0, 2.0, 1.5, 0.5
    cs = build_cspace(rectangle(c, d, "p1"), rectangle(a, b, "p2"), Pose(1.0, -2.0, 0.4), Pose(-c, 0.0, 0.0),
                      UncertaintyModel())
    # both parts turned by the same 0.4 rad: still a rectangle sum, area (a + c)(b + d)
    assert cs.c_obstacle.area == pytest.approx((a + c) * (b + d), rel=1e-12)


@FAST
@given(convex_points, convex_points)
def test_convex_pair_area_matches_the_mixed_area_identity(pts_a, pts_b):
    a, b = _convex(pts_a), _convex(pts_b)
    if a is None or b is None:
        return
    minus_b = -b
    # area(A ⊕ -B) = area(A) + area(B) + 2 V(A, -B), mixed area from support functions
    expected = shoelace(a) + shoelace(b) + 2 * mixed_area(a, minus_b)
    assert c_obstacle(Polygon(a), Polygon(b)).area == pytest.approx(expected, rel=1e-10)
    assert shoelace(minkowski_sum_convex(a, minus_b)) == pytest.approx(expected, rel=1e-10)


def test_convex_sum_merges_parallel_edges():
    out = minkowski_sum_convex([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 0], [2, 0], [0, 1]])
    # hand: edges at 0 (merged), 90, 153.4, 180 and 270 (merged) degrees
    assert out.tolist() == [[0, 0], [3, 0], [3, 1], [1, 2], [0, 2]]


# ----------------------------------------------------------------------------------------------
# Acceptance 2: non-convex sums against brute force
# ----------------------------------------------------------------------------------------------


@FAST
@given(random_star, random_star)
@example(star_polygon([1.0] * 8, 2.4375), star_polygon([2.0, 1.0, 1.0, 0.5, 1.0, 1.0, 1.0, 1.0], 2.4375))
def test_non_convex_c_obstacle_matches_brute_force(obstacle, robot):
    cobs = c_obstacle(Polygon(obstacle), Polygon(robot))
    reference = brute_force_sum(fan(obstacle), [-t for t in fan(robot)])
    assert cobs.area == pytest.approx(reference.area, abs=1e-9)
    assert cobs.symmetric_difference(reference).area <= 1e-9
    # and against pyclipper on the whole polygons (integer grid 2^-30: looser)
    assert cobs.area == pytest.approx(clipper_sum_area(obstacle, -robot), rel=1e-7)


HOLE_PIECES = [np.array(r, float) for r in (
    # hand decomposition of the 4x4 square with its centred 2x2 hole into four rectangles
    [[0, 0], [4, 0], [4, 1], [0, 1]], [[0, 3], [4, 3], [4, 4], [0, 4]],
    [[0, 1], [1, 1], [1, 3], [0, 3]], [[3, 1], [4, 1], [4, 3], [3, 3]],
)]


def _turned_pieces(part: Part, pieces_local, angle: float) -> list[np.ndarray]:
    """Reflected robot pieces, -R(angle)(piece - centroid), for the brute-force reference."""
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return [-((np.asarray(p, float) - part.centroid) @ rot.T) for p in pieces_local]


def test_c_obstacle_keeps_the_hole_a_small_robot_fits_in(holed_square, triangle):
    small = Part(np.asarray(triangle.vertices_local) * 0.25, name="small")
    cobs = c_obstacle(Polygon(holed_square.vertices_local, holed_square.holes_local), robot_polygon(small, 0.3))
    reference = brute_force_sum(HOLE_PIECES, _turned_pieces(small, [small.vertices_local], 0.3))
    assert cobs.area == pytest.approx(reference.area, abs=1e-9)
    assert cobs.symmetric_difference(reference).area <= 1e-9
    assert len(cobs.interiors) == 1


def test_c_obstacle_of_a_holed_obstacle_and_an_l_robot_matches_brute_force(holed_square, l_part):
    cobs = c_obstacle(Polygon(holed_square.vertices_local, holed_square.holes_local), robot_polygon(l_part, 0.3))
    # the L of conftest is a 3x1 bar plus a 1x2 bar on its left end
    bars = [[[0, 0], [3, 0], [3, 1], [0, 1]], [[0, 1], [1, 1], [1, 3], [0, 3]]]
    reference = brute_force_sum(HOLE_PIECES, _turned_pieces(l_part, bars, 0.3))
    assert cobs.area == pytest.approx(reference.area, abs=1e-9)
    assert cobs.symmetric_difference(reference).area <= 1e-9


# ----------------------------------------------------------------------------------------------
# Convex decomposition
# ----------------------------------------------------------------------------------------------


def _is_convex_ccw(ring: np.ndarray) -> bool:
    e = np.roll(ring, -1, axis=0) - ring
    turns = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool(np.all(turns >= -1e-12))


@pytest.mark.parametrize("fixture, most", [("l_part", 2), ("holed_square", 8), ("unit_square", 1)])
def test_convex_decomposition_tiles_the_polygon(fixture, most, request):
    part = request.getfixturevalue(fixture)
    poly = Polygon(part.vertices_local, part.holes_local)
    pieces = convex_decomposition(poly)
    assert 1 <= len(pieces) <= most
    assert all(_is_convex_ccw(p) for p in pieces)
    union = shapely.unary_union([Polygon(p) for p in pieces])
    assert sum(shoelace(p) for p in pieces) == pytest.approx(poly.area, rel=1e-12)  # disjoint interiors
    assert union.symmetric_difference(poly).area <= 1e-12


@FAST
@given(random_star)
def test_convex_decomposition_of_random_polygons(ring):
    poly = Polygon(ring)
    pieces = convex_decomposition(poly)
    assert all(_is_convex_ccw(p) for p in pieces)
    assert sum(shoelace(p) for p in pieces) == pytest.approx(poly.area, rel=1e-10)
    # Hertel–Mehlhorn uses no more pieces than a triangulation (n - 2 triangles)
    assert len(pieces) <= len(ring) - 2


# ----------------------------------------------------------------------------------------------
# Acceptance 3: the enlarged robot, and the paper's box
# ----------------------------------------------------------------------------------------------


def _uncovered(region, part: Part, angles) -> float:
    return max(robot_polygon(part, a).difference(region).area for a in angles)


@pytest.mark.parametrize("fixture, theta, phi", [
    ("l_part", 0.3, 0.2), ("triangle", -1.0, 0.05), ("holed_square", 0.0, 0.4), ("l_part", 1.0, 1.9),
])
def test_enlarged_robot_contains_every_sampled_orientation(fixture, theta, phi, request):
    part = request.getfixturevalue(fixture)
    enlarged = enlarge_robot(part, theta, phi)
    assert _uncovered(enlarged.region, part, np.linspace(theta - phi, theta + phi, 201)) <= 1e-12 * part.area


@FAST
@given(random_star, st.floats(-math.pi, math.pi), st.floats(0.01, 1.2))
def test_enlarged_robot_contains_random_parts_at_every_sampled_orientation(ring, theta, phi):
    part = Part(ring)
    enlarged = enlarge_robot(part, theta, phi)
    assert _uncovered(enlarged.region, part, np.linspace(theta - phi, theta + phi, 61)) <= 1e-12 * part.area


def test_enlarged_robot_is_tight_to_its_arc_tolerance(l_part):
    theta, phi, count = 0.3, 0.2, 4001
    enlarged = enlarge_robot(l_part, theta, phi, arc_tolerance=1e-3)
    samples = shapely.unary_union([robot_polygon(l_part, a) for a in np.linspace(theta - phi, theta + phi, count)])
    ring = np.asarray(enlarged.region.exterior.coords)
    dense = np.vstack([np.linspace(a, b, 20, endpoint=False) for a, b in zip(ring[:-1], ring[1:])])
    # the sampled union's boundary dips between consecutive vertex copies by less than their
    # spacing R * step (hand bound), so E is within excess + R * step of it
    step = 2 * phi / (count - 1)
    assert enlarged.excess <= 1e-3
    assert shapely.distance(samples, shapely.points(dense)).max() <= enlarged.excess + l_part.radius * step


def test_enlarged_robot_without_orientation_uncertainty_is_the_robot(l_part):
    enlarged = enlarge_robot(l_part, 0.7, 0.0)
    assert enlarged.region.equals(robot_polygon(l_part, 0.7)) and enlarged.excess == 0.0


def test_paper_box_misses_intermediate_orientations_of_a_thin_bar():
    bar = rectangle(4.0, 0.2, "bar")
    phi = 0.3  # > atan(0.2 / 4) = 0.04996: a corner passes the x-axis inside the interval
    boxed = paper_box(bar, 0.0, phi)
    # hand: the extremes reach x = 2 cos(phi) + 0.1 sin(phi) = 1.940, but at the angle
    # -atan(0.05) the corner (2, 0.1) reaches the half-diagonal sqrt(4.01) = 2.0025
    assert boxed.bounds[2] == pytest.approx(2 * math.cos(phi) + 0.1 * math.sin(phi), rel=1e-14)
    worst = robot_polygon(bar, -math.atan(0.05))
    assert worst.bounds[2] == pytest.approx(math.sqrt(4.01), rel=1e-14)
    assert worst.difference(boxed).area > 1e-3
    assert robot_polygon(bar, 0.0).difference(boxed).area > 1e-3  # even the nominal orientation
    assert _uncovered(enlarge_robot(bar, 0.0, phi).region, bar, np.linspace(-phi, phi, 101)) <= 1e-12


def test_paper_box_holds_a_squat_rectangle():
    block = rectangle(2.0, 1.0, "block")
    phi = 0.1  # < atan(1 / 2) = 0.46: the extremes set the box
    boxed = paper_box(block, 0.0, phi)
    assert _uncovered(boxed, block, np.linspace(-phi, phi, 101)) <= 1e-12
    assert boxed.bounds[2] == pytest.approx(math.cos(phi) + 0.5 * math.sin(phi), rel=1e-14)


def test_enlarged_c_obstacle_covers_the_c_obstacle_at_every_orientation(l_part, triangle):
    theta, phi = 0.2, 0.15
    obstacle = Polygon(triangle.vertices_local)
    enlarged = c_obstacle(obstacle, enlarge_robot(l_part, theta, phi).region)
    for a in np.linspace(theta - phi, theta + phi, 9):
        assert c_obstacle(obstacle, robot_polygon(l_part, a)).difference(enlarged).area <= 1e-10


# ----------------------------------------------------------------------------------------------
# Goal region, kernel, delta
# ----------------------------------------------------------------------------------------------

NOTCHED = Part([[-3, 0], [3, 0], [3, 4], [1.5, 4], [1.5, 2], [-1.5, 2], [-1.5, 4], [-3, 4]], name="notched")
"""A 6x4 block with a 3-wide, 2-deep notch from the top (a gross pocket for a unit square)."""
SQUARE = rectangle(1.0, 1.0, "square")


def notch_cspace(model: UncertaintyModel, **kwargs):
    # the square sits at the bottom of the notch: its frame origin at (-0.5, 2)
    return build_cspace(SQUARE, NOTCHED, Pose(0, 0, 0), Pose(-0.5, 2.0, 0.0), model, **kwargs)


def test_gross_notch_goal_region_and_delta():
    cs = notch_cspace(UncertaintyModel(0.1, 0.0, 0.2))
    tol = cs.goal_tolerance
    assert tol == pytest.approx(0.05)  # default: 5 % of sqrt(S_p)
    # hand: the square's centre ranges over [-1, 1] x [2.5, 3.5 + tol] (walls and floor exact,
    # the top allows tol above the block)
    assert cs.goal_region.area == pytest.approx(2.0 * (1.0 + tol), rel=1e-9)
    assert cs.goal_region.bounds == pytest.approx((-1.0, 2.5, 1.0, 3.5 + tol), abs=1e-9)
    # pocket = the notch (the square does not stick out): S_g = 6, S_p = 1
    assert cs.goal_area == pytest.approx(6.0, rel=1e-12)
    assert cs.size_difference_rate == pytest.approx(5.0, rel=1e-12)
    assert cs.classification == "gross" and cs.feasible
    np.testing.assert_allclose(cs.assembly_reference, [0.0, 2.5], atol=1e-15)


def test_kernel_keeps_the_goal_edges_that_lie_on_the_c_obstacle():
    r = 0.1
    cs = notch_cspace(UncertaintyModel(r, 0.0, 0.2))
    tol = cs.goal_tolerance
    # hand: only the goal's top edge borders free space, so the kernel is [-1, 1] x [2.5, 3.5 + tol - r]
    exact = box(-1.0, 2.5, 1.0, 3.5 + tol - r)
    assert cs.goal_kernel.difference(exact).area <= 1e-12
    assert cs.goal_kernel.area >= 0.995 * exact.area
    plain = goal_kernel(cs.goal_region, r)
    assert plain.difference(box(-1 + r, 2.5 + r, 1 - r, 3.5 + tol - r)).area <= 1e-12


def test_kernel_is_conservative_at_reflex_vertices():
    goal = Polygon([[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]])  # an L with a reflex vertex at (1, 1)
    r = 0.3
    kernel = goal_kernel(goal, r)
    ring = np.asarray(kernel.exterior.coords)
    dense = np.vstack([np.linspace(a, b, 50, endpoint=False) for a, b in zip(ring[:-1], ring[1:])])
    # every point of the kernel's boundary is at least r from the goal's boundary (disk inside)
    distances = shapely.distance(goal.boundary, shapely.points(dense))
    assert distances.min() >= r * (1 - 1e-12)
    assert kernel.area >= 0.99 * (goal.buffer(-r, quad_segs=256).area)


def test_precise_fit_has_small_delta():
    notch = Part([[-2, 0], [2, 0], [2, 2], [0.55, 2], [0.55, 1], [-0.55, 1], [-0.55, 2], [-2, 2]], name="tight")
    cs = build_cspace(SQUARE, notch, Pose(0, 0, 0), Pose(-0.5, 1.0, 0.0), UncertaintyModel(0.01, 0.0, 0.1))
    # pocket 1.1 x 1 against S_p = 1: delta = 0.1 < 0.2 (hand)
    assert cs.size_difference_rate == pytest.approx(0.1, rel=1e-9)
    assert cs.classification == "precise"
    assert cs.feasible


def test_zero_clearance_with_orientation_uncertainty_has_no_goal():
    notch = Part([[-2, 0], [2, 0], [2, 2], [0.5, 2], [0.5, 1], [-0.5, 1], [-0.5, 2], [-2, 2]], name="exact")
    cs = build_cspace(SQUARE, notch, Pose(0, 0, 0), Pose(-0.5, 1.0, 0.0), UncertaintyModel(0.01, 0.05, 0.1))
    assert not cs.feasible and cs.goal_region.is_empty
    assert "goal region is empty" in cs.reason


def test_kernel_empty_when_the_position_disk_is_too_large():
    notch = Part([[-2, 0], [2, 0], [2, 2], [0.55, 2], [0.55, 1], [-0.55, 1], [-0.55, 2], [-2, 2]], name="tight")
    cs = build_cspace(SQUARE, notch, Pose(0, 0, 0), Pose(-0.5, 1.0, 0.0), UncertaintyModel(0.2, 0.0, 0.1))
    # the goal is tol = 0.05 deep along its only free edge, less than r = 0.2
    assert not cs.feasible and cs.goal_kernel.is_empty and "goal kernel is empty" in cs.reason


def test_a_goal_given_in_c_space_is_clipped_to_free_space():
    goal = box(-1.2, 2.4, 1.2, 3.0)  # pokes into the C-obstacle on three sides
    cs = notch_cspace(UncertaintyModel(0.0, 0.0, 0.2), goal_region=goal)
    assert cs.goal_region.area == pytest.approx(2.0 * 0.5, rel=1e-9)
    # S_g: the square swept over the clipped goal, a 3 x 1.5 box (hand)
    assert cs.goal_area == pytest.approx(3.0 * 1.5, rel=1e-9)


def test_erode_matches_a_hand_computed_erosion():
    eroded = erode(box(0, 0, 4, 3), box(-0.5, -0.25, 0.5, 0.25))
    # hand: a 1 x 0.5 box fits in a 4 x 3 box when its centre is 0.5 and 0.25 from the sides
    assert eroded.symmetric_difference(box(0.5, 0.25, 3.5, 2.75)).area <= 1e-12
    notched = erode(Polygon(NOTCHED.vertices_local), box(-0.5, -0.5, 0.5, 0.5))
    # the unit square fits in the notched block in the lower slab and in the two towers beside the notch
    expected = box(-2.5, 0.5, 2.5, 1.5).union(box(-2.5, 0.5, -2.0, 3.5)).union(box(2.0, 0.5, 2.5, 3.5))
    assert notched.symmetric_difference(expected).area <= 1e-12


def test_minkowski_sum_of_non_convex_parts_matches_brute_force(l_part, triangle):
    total = minkowski_sum(Polygon(l_part.vertices_local), Polygon(triangle.vertices_local))
    bars = [np.array(r, float) for r in ([[0, 0], [3, 0], [3, 1], [0, 1]], [[0, 1], [1, 1], [1, 3], [0, 3]])]
    reference = brute_force_sum(bars, [np.asarray(triangle.vertices_local, float)])
    assert total.symmetric_difference(reference).area <= 1e-12


def test_size_difference_rate_and_classification():
    assert size_difference_rate(1.2, 1.0) == pytest.approx(0.2)
    assert classify_assembly(0.2) == "precise" and classify_assembly(0.21) == "gross"
    assert classify_assembly(0.1, threshold=0.05) == "gross"


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------


def test_overlapping_assembly_pose_is_rejected():
    with pytest.raises(UncertaintyError) as info:
        build_cspace(SQUARE, NOTCHED, Pose(0, 0, 0), Pose(-0.5, 1.5, 0.0), UncertaintyModel())
    message = str(info.value)
    assert "assembly_relative_pose" in message and "overlap of area 0.5" in message and "'square'" in message


@pytest.mark.parametrize("goal, words", [
    (Polygon([[0, 0], [1, 1], [1, 0], [0, 1]]), ["goal_region", "valid polygon", "Self-intersection"]),
    (Polygon(), ["goal_region", "non-empty"]),
    (box(-3, 0, 3, 1), ["goal_region", "inside the C-obstacle"]),
    ([[0, 0], [1, 0], [1, 1]], ["goal_region", "shapely Polygon", "list"]),
])
def test_bad_goal_regions_are_rejected(goal, words):
    with pytest.raises(UncertaintyError) as info:
        notch_cspace(UncertaintyModel(), goal_region=goal)
    for word in words:
        assert word in str(info.value)


def test_bad_threshold_and_model_are_rejected():
    with pytest.raises(UncertaintyError, match=r"precision_threshold: expected a number in \(0, 1\), got 1.5"):
        notch_cspace(UncertaintyModel(), precision_threshold=1.5)
    with pytest.raises(UncertaintyError, match=r"model: expected an UncertaintyModel, got dict"):
        build_cspace(SQUARE, NOTCHED, Pose(0, 0, 0), Pose(-0.5, 2.0, 0.0), {"r": 0.1})
    with pytest.raises(UncertaintyError, match=r"half_width \(phi\): expected a finite number >= 0"):
        enlarge_robot(SQUARE, 0.0, -0.1)
    with pytest.raises(UncertaintyError, match=r"radius \(r\): expected a finite number >= 0"):
        goal_kernel(box(0, 0, 1, 1), -0.1)
    with pytest.raises(UncertaintyError, match=r"part_area \(S_p\): expected a finite number > 0"):
        size_difference_rate(1.0, 0.0)
