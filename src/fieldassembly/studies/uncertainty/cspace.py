"""Configuration space of the final push: enlarged robot, C-obstacle, goal region and goal kernel.

Frames, units and symbols are in ``docs/conventions.md``. Section 4.2 of the paper treats the
inserting part P1 as a robot translating in the plane, with its centroid as reference point, and
the inserted part P2 as the obstacle. Every geometry here is a shapely polygon (or multipolygon).
Robot shapes are given *relative to the reference point*, in world axes: the robot placed at
reference point ``q`` occupies ``q + shape``.

Choices, and why:

* **Enlarged robot** (:func:`enlarge_robot`). The exact union of the robot over the orientation
  interval ``[theta - phi, theta + phi]`` is ``B ∪ ⋃_e sweep(e)``: the first copy and the
  regions swept by its boundary edges (a point of a later copy either stays inside the rotating
  body back to the first copy, or its pre-image crosses the boundary on the way). An edge split at
  the foot of the perpendicular from the reference point has monotone radius, so its sweep is
  the curvilinear quadrilateral bounded by the two copies of the edge, the arc of its far end and
  the arc of its near end. Arcs are polygonized *outward*: circumscribed polylines for outer arcs,
  inscribed chords for inner arcs (both add area, never remove it). The result contains every
  intermediate orientation and exceeds the exact union by at most ``arc_tolerance`` (Hausdorff).
  The paper's box (:func:`paper_box`, Figure 5) is kept for comparison; it misses intermediate
  orientations whenever a vertex that sets the box's extent passes a box axis inside the
  interval, for a ``w × h`` rectangle (w >= h) whenever ``phi > atan(h / w)``.
* **Minkowski sums** (:func:`minkowski_sum`). Both operands are split into convex pieces by
  Hertel–Mehlhorn (constrained Delaunay triangulation, then greedy removal of diagonals whose
  removal keeps both sides convex; at most four times the optimal count); each convex pair is
  summed exactly by merging edge sequences by angle; the sums are unioned with shapely. Where the
  triangulation of nearly collinear chains is not a clean tiling, the plain triangles are used.
* **Goal region** (default of :func:`build_cspace`). The workspace pocket is the component of
  ``convex_hull(P2 ∪ P1_assembled) - P2`` that holds the assembled P1. The assembly counts as done
  when the robot, at every orientation of the interval, lies inside that pocket grown by
  ``goal_tolerance``: ``goal = {q : q + E ⊂ pocket ⊕ D(tol)} ∩ closure(C-free)``, an erosion of the
  grown pocket by the enlarged robot ``E``. Without the tolerance a part whose assembled pose
  touches the hull on opposite sides (a peg pushed home) would have a goal of zero area; with it
  the goal is the set of collision-free placements within about ``tol`` of fully home, and a
  zero-clearance fit still yields a degenerate goal, reported as infeasible. A goal given in
  C-space is only clipped to the closure of C-free.
* **Goal kernel** (:func:`goal_kernel`). Goal points whose position disk of radius r, restricted
  to C-free, stays in the goal (Latombe 1991, ch. 11): the true position is never inside the
  C-obstacle, so the kernel reaches the goal's edges that lie on it and a push sliding along a wall
  can still end in it. GEOS ``buffer(-r')`` with round joins (mitre joins would cut corners at
  reflex vertices and overstate the kernel), and ``r'`` enlarged so that the chords GEOS uses for
  arcs stay outside the true circles.
* **Size difference rate** ``delta = (S_g - S_p) / S_p`` with ``S_g`` the pocket's area (or, for a
  goal given in C-space, the area the part sweeps over it) and ``S_p`` the area of P1; gross when
  ``delta > threshold`` (0.2 by default, section 4.1), precise otherwise. When the assembled P1
  sticks out of P2 the hull adds the wedges beside the protruding part to the pocket, so a peg
  whose body overhangs the slot block counts as gross (delta about 0.36 for a 2×2 body with a tab
  fitting its slot to 0.1) even though its tab fits closely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon, box

from fieldassembly.errors import InvalidGeometryError, UncertaintyError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import (
    EMPTY,
    check_polygonal,
    clean,
    minkowski_sum,
    polygon_parts,
    rings_of,
    scene_scale,
)
from fieldassembly.geometry.pose import Pose, rotation_matrix
from fieldassembly.studies.uncertainty.model import UncertaintyModel
from fieldassembly.validators import nonnegative, positive

__all__ = [
    "robot_polygon",
    "EnlargedRobot",
    "enlarge_robot",
    "paper_box",
    "c_obstacle",
    "erode",
    "goal_kernel",
    "size_difference_rate",
    "classify_assembly",
    "CSpace",
    "build_cspace",
]


# ----------------------------------------------------------------------------------------------
# Small geometry helpers
# ----------------------------------------------------------------------------------------------


def _rotate_points(points: np.ndarray, angle: float) -> np.ndarray:
    return points @ rotation_matrix(angle).T


def _rings_relative(part: Part, orientation: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """Shell and holes of the part turned to ``orientation``, relative to its centroid."""
    shell = _rotate_points(part.vertices_local - part.centroid, orientation)
    holes = [_rotate_points(h - part.centroid, orientation) for h in part.holes_local]
    return shell, holes


def robot_polygon(part: Part, orientation: float) -> Polygon:
    """The part at world angle ``orientation``, relative to its centroid (the reference point).

    >>> robot_polygon(Part([[0, 0], [2, 0], [2, 1], [0, 1]]), 0.0).bounds
    (-1.0, -0.5, 1.0, 0.5)
    """
    shell, holes = _rings_relative(part, float(orientation))
    return Polygon(shell, holes)


# ----------------------------------------------------------------------------------------------
# Robot enlarged for orientation uncertainty
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnlargedRobot:
    """A region holding the robot at every orientation of ``[orientation ± half_width]``.

    Attributes
    ----------
    region : Polygon or MultiPolygon
        The conservative region, relative to the reference point, world axes.
    nominal : Polygon
        The robot at ``orientation``.
    orientation, half_width : float
        theta and phi (rad).
    arc_tolerance : float
        Requested bound on the outward polygonization error of the arcs (length).
    excess : float
        Achieved bound on the Hausdorff distance from ``region`` to the exact swept union.
    """

    region: Polygon | MultiPolygon
    nominal: Polygon
    orientation: float
    half_width: float
    arc_tolerance: float
    excess: float


def _outer_arc(point: np.ndarray, span: float, tol: float) -> tuple[np.ndarray, float]:
    """Circumscribed polyline over the arc of ``point`` turned by ``[0, span]`` (intermediate vertices)."""
    radius = float(np.hypot(*point))
    if radius == 0.0 or span == 0.0:
        return np.empty((0, 2)), 0.0
    half_step = math.acos(1.0 / (1.0 + tol / radius))
    count = max(1, math.ceil(span / (2.0 * half_step)))
    step = span / count
    base = math.atan2(point[1], point[0])
    angles = base + (np.arange(count) + 0.5) * step
    far = radius / math.cos(step / 2.0)
    return far * np.stack([np.cos(angles), np.sin(angles)], axis=1), far - radius


def _inner_arc(point: np.ndarray, span: float, tol: float) -> tuple[np.ndarray, float]:
    """Inscribed polyline over the same arc, from its end back to its start (intermediate vertices)."""
    radius = float(np.hypot(*point))
    if radius == 0.0 or span == 0.0:
        return np.empty((0, 2)), 0.0
    if tol >= radius:
        count = 1
    else:
        count = max(1, math.ceil(span / (2.0 * math.acos(1.0 - tol / radius))))
    step = span / count
    base = math.atan2(point[1], point[0])
    angles = base + np.arange(count - 1, 0, -1) * step
    return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1), radius * (1 - math.cos(step / 2.0))


def _edge_sweeps(a: np.ndarray, b: np.ndarray, span: float, tol: float) -> tuple[list[Polygon], float]:
    """Regions swept by the segment ``ab`` turned about the origin by angles in ``[0, span]``."""
    ab = b - a
    length_sq = float(ab @ ab)
    if length_sq == 0.0:
        return [], 0.0
    t = -float(a @ ab) / length_sq
    if 0.0 < t < 1.0:
        foot = a + t * ab
        pieces = [(foot, a), (foot, b)]
    elif t <= 0.0:
        pieces = [(a, b)]
    else:
        pieces = [(b, a)]
    rot = rotation_matrix(span)
    out, excess = [], 0.0
    for near, far in pieces:
        if float(np.hypot(*(far - near))) == 0.0:
            continue
        outer, e_out = _outer_arc(far, span, tol)
        inner, e_in = _inner_arc(near, span, tol)
        excess = max(excess, e_out, e_in)
        ring = np.vstack([near, far, outer, rot @ far, rot @ near, inner])
        poly = Polygon(ring)
        if not poly.is_valid or poly.area <= 0.0:
            # near-degenerate (tiny or nearly radial) pieces: the hull of the boundary still holds
            # the region it bounds
            poly = shapely.MultiPoint(ring).convex_hull
        if isinstance(poly, Polygon) and poly.area > 0.0:
            out.append(poly)
    return out, excess


def enlarge_robot(part: Part, orientation: float, half_width: float, *,
                  arc_tolerance: float | None = None) -> EnlargedRobot:
    """Build a region that holds the robot at every orientation in ``[orientation ± half_width]``.

    Parameters
    ----------
    part : Part
        The robot (the inserting part P1); its centroid is the reference point.
    orientation : float
        Nominal world angle theta of the part's frame (rad).
    half_width : float
        phi, >= 0 (rad).
    arc_tolerance : float, optional
        Bound on the outward polygonization error of the arcs; defaults to 1e-3 of the largest
        vertex distance from the centroid.

    Returns
    -------
    EnlargedRobot
        The construction is exact up to the outward arc polygonization (module docstring), so the
        region contains every intermediate orientation.
    """
    theta = float(orientation)
    phi = nonnegative(half_width, "enlarge_robot.half_width (phi)", UncertaintyError)
    nominal = robot_polygon(part, theta)
    radius = part.radius
    tol = positive(arc_tolerance, "enlarge_robot.arc_tolerance", UncertaintyError) if arc_tolerance is not None else 1e-3 * radius
    if phi == 0.0:
        return EnlargedRobot(nominal, nominal, theta, 0.0, tol, 0.0)
    total = 2.0 * phi
    # the sweep polygons need arcs below pi (chords and tangent polylines stay simple); quarter
    # turns keep them well inside that
    count = max(1, math.ceil(total / (math.pi / 2)))
    span = total / count
    pieces: list[Polygon] = []
    excess = 0.0
    for i in range(count):
        start = theta - phi + i * span
        shell, holes = _rings_relative(part, start)
        pieces.append(Polygon(shell, holes))
        for ring in (shell, *holes):
            for j in range(len(ring)):
                polys, e = _edge_sweeps(ring[j], ring[(j + 1) % len(ring)], span, tol)
                pieces.extend(polys)
                excess = max(excess, e)
    region = clean(shapely.unary_union(pieces), radius)
    return EnlargedRobot(region, nominal, theta, phi, tol, excess)


def paper_box(part: Part, orientation: float, half_width: float) -> Polygon:
    """The paper's construction (Figure 5): the smallest box around the two extreme orientations.

    The box is aligned with the part's axes at the nominal ``orientation`` (for orientation 0,
    the world axes of Figure 5) and given relative to the reference point.

    It is *not* conservative in general: the extent of the turning part along a box axis peaks at
    an intermediate angle whenever a vertex that sets that extent crosses the axis inside the
    interval. For a ``w × h`` rectangle with ``w >= h`` this happens when ``phi > atan(h / w)``;
    then even the nominal orientation sticks out of the box.
    """
    theta = float(orientation)
    phi = nonnegative(half_width, "paper_box.half_width (phi)", UncertaintyError)
    local = part.vertices_local - part.centroid
    pts = np.vstack([_rotate_points(local, -phi), _rotate_points(local, phi)])
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return Polygon(_rotate_points(corners, theta))


# ----------------------------------------------------------------------------------------------
# Convex decomposition and Minkowski sums
# ----------------------------------------------------------------------------------------------


MAX_SUM_PAIRS = 250_000
"""Most convex pairs of one Minkowski sum of the C-space (about 15 s at the budget; docs/scenario.md, Limits)."""
MAX_C_OBSTACLE_VERTICES = 1500
"""Most vertices of a C-obstacle: the goal kernel and the backprojection grow faster than linearly in them."""


def _reflect(geometry: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    return affinity.scale(geometry, xfact=-1.0, yfact=-1.0, origin=(0.0, 0.0))


def _bounded_sum(a, b, what: str) -> Polygon | MultiPolygon:
    """:func:`minkowski_sum` within :data:`MAX_SUM_PAIRS`, refused as an UncertaintyError beyond it."""
    try:
        return minkowski_sum(a, b, max_pairs=MAX_SUM_PAIRS)
    except InvalidGeometryError as exc:
        raise UncertaintyError(f"{what}: {exc} (docs/scenario.md, Limits); the parts' outlines are too detailed for "
                               "the uncertainty analysis: simplify them, or leave out the uncertainty section") from None


def c_obstacle(obstacle: Polygon | MultiPolygon, robot: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    """The C-obstacle ``obstacle ⊕ (-robot)``: reference points where the robot meets the obstacle.

    Parameters
    ----------
    obstacle : Polygon or MultiPolygon
        The obstacle in the world (P2).
    robot : Polygon or MultiPolygon
        The robot relative to its reference point (for instance :attr:`EnlargedRobot.region`).

    >>> c_obstacle(box(0, 0, 2, 1), box(-0.5, -0.5, 0.5, 0.5)).area  # (2 + 1)(1 + 1)
    6.0

    Raises
    ------
    UncertaintyError
        Beyond the budgets :data:`MAX_SUM_PAIRS` and :data:`MAX_C_OBSTACLE_VERTICES`.
    """
    cobs = _bounded_sum(obstacle, _reflect(robot), "C-obstacle")
    corners = sum(len(r) for r in rings_of(cobs))
    if corners > MAX_C_OBSTACLE_VERTICES:
        raise UncertaintyError(
            f"C-obstacle: {corners} vertices, more than the budget of {MAX_C_OBSTACLE_VERTICES} (docs/scenario.md, "
            "Limits); the parts' outlines are too detailed for the uncertainty analysis: simplify them, or leave out "
            "the uncertainty section")
    return cobs


def erode(region: Polygon | MultiPolygon, shape: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    """``{q : q + shape ⊂ region}``, the erosion of ``region`` by ``shape``.

    Computed as the complement of ``complement(region) ⊕ (-shape)`` inside a frame wide enough that
    the frame's own edges cannot reach any point of the answer.
    """
    if region.is_empty:
        return EMPTY
    reach = max(float(np.hypot(*c)) for p in polygon_parts(shape) for c in np.asarray(p.exterior.coords))
    x0, y0, x1, y1 = region.bounds
    inner = box(x0 - reach, y0 - reach, x1 + reach, y1 + reach)
    frame = box(x0 - 2 * reach - 1e-3 * (x1 - x0 + reach), y0 - 2 * reach - 1e-3 * (y1 - y0 + reach),
                x1 + 2 * reach + 1e-3 * (x1 - x0 + reach), y1 + 2 * reach + 1e-3 * (y1 - y0 + reach))
    outside = frame.difference(region)
    blocked = _bounded_sum(outside, _reflect(shape), "goal region (erosion)")
    return clean(inner.difference(blocked), scene_scale(region))


def goal_kernel(goal: Polygon | MultiPolygon, radius: float, *, obstacles: Polygon | MultiPolygon | None = None,
                quad_segs: int = 16) -> Polygon | MultiPolygon:
    """The goal kernel: goal points whose position-uncertainty disk cannot leave the goal.

    Parameters
    ----------
    goal : Polygon or MultiPolygon
        The goal region in C-space.
    radius : float
        The position uncertainty ``r`` >= 0.
    obstacles : Polygon or MultiPolygon, optional
        The C-obstacle. When given, the kernel is ``{q in goal : disk(q, r) ∩ C-free ⊂ goal}``
        (Latombe 1991, ch. 11): the true position is always collision-free, so disk points inside
        the C-obstacle are not possible positions, and the kernel reaches the goal's edges that lie
        on the C-obstacle. Without it, the plain erosion ``{q : disk(q, r) ⊂ goal}``.
    quad_segs : int
        Segments per quarter circle of GEOS's arcs.

    Notes
    -----
    Erosion by a disk is ``buffer(-r')`` with ``join_style="round"``: at a reflex vertex the
    kernel's boundary is a circle arc about that vertex, and mitre joins would replace it by a
    corner that reaches inside the circle. GEOS draws arcs as chords with an angular step below
    ``1.5 (pi/2) / quad_segs``; ``r' = r / cos(0.75 (pi/2) / quad_segs)`` keeps every chord outside
    the true circle, so the returned kernel lies inside the exact one.
    """
    r = nonnegative(radius, "goal_kernel.radius (r)", UncertaintyError)
    if r == 0.0 or goal.is_empty:
        return goal
    grown = r / math.cos(0.75 * (math.pi / 2) / quad_segs)
    scale = scene_scale(goal)
    if obstacles is None or obstacles.is_empty:
        return clean(goal.buffer(-grown, quad_segs=quad_segs, join_style="round"), scale)
    blocked = shapely.union(goal, obstacles)
    eroded = blocked.buffer(-grown, quad_segs=quad_segs, join_style="round")
    return clean(eroded.intersection(goal), scale)


def size_difference_rate(goal_area: float, part_area: float) -> float:
    """delta = (S_g - S_p) / S_p (section 4.1).

    >>> size_difference_rate(1.5, 1.0)
    0.5
    """
    s_g = nonnegative(goal_area, "size_difference_rate.goal_area (S_g)", UncertaintyError)
    s_p = positive(part_area, "size_difference_rate.part_area (S_p)", UncertaintyError)
    return (s_g - s_p) / s_p


def classify_assembly(delta: float, threshold: float = 0.2) -> str:
    """``"gross"`` when ``delta > threshold``, else ``"precise"`` (section 4.1; threshold in (0, 1))."""
    t = positive(threshold, "classify_assembly.threshold", UncertaintyError)
    if t >= 1.0:
        raise UncertaintyError(f"classify_assembly.threshold: expected a number in (0, 1), got {threshold!r}")
    return "gross" if float(delta) > t else "precise"


# ----------------------------------------------------------------------------------------------
# The whole C-space of the final push
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CSpace:
    """Everything section 4.2 builds before the backprojection, and what Figure 6 draws.

    Attributes
    ----------
    model : UncertaintyModel
    orientation : float
        World angle of P1's frame at assembly (and during the final push).
    assembly_reference : (2,) array
        P1's centroid at assembly, world frame: the C-space point where the assembly is exact.
    obstacle : Polygon
        P2 in the world (the obstacle).
    assembled : Polygon
        P1 at its assembly pose, in the world.
    robot : Polygon
        P1 at ``orientation``, relative to its centroid.
    enlarged_robot : EnlargedRobot
        P1 grown for the orientation uncertainty ``phi``.
    paper_box : Polygon
        The paper's two-extreme box (Figure 5), relative to the centroid, for comparison.
    c_obstacle : Polygon or MultiPolygon
        ``obstacle ⊕ (-enlarged robot)``.
    pocket : Polygon or MultiPolygon
        The workspace goal, where the assembled P1 sits (empty when a C-space goal was given).
    goal_region, goal_kernel : Polygon or MultiPolygon
        C-space goal (inside the closure of C-free) and its erosion by ``r``.
    goal_area, part_area : float
        ``S_g`` and ``S_p``.
    size_difference_rate : float
        ``delta``.
    classification : str
        ``"gross"`` or ``"precise"``.
    threshold, goal_tolerance : float
    feasible : bool
        False when the goal region or its kernel is empty (the reason says which).
    reason : str
    """

    model: UncertaintyModel
    orientation: float
    assembly_reference: np.ndarray
    obstacle: Polygon
    assembled: Polygon
    robot: Polygon
    enlarged_robot: EnlargedRobot
    paper_box: Polygon
    c_obstacle: Polygon | MultiPolygon
    pocket: Polygon | MultiPolygon
    goal_region: Polygon | MultiPolygon
    goal_kernel: Polygon | MultiPolygon
    goal_area: float
    part_area: float
    size_difference_rate: float
    classification: str
    threshold: float
    goal_tolerance: float
    feasible: bool
    reason: str


def _pocket(obstacle: Polygon, assembled: Polygon) -> Polygon | MultiPolygon:
    hull = shapely.union(obstacle, assembled).convex_hull
    pocket = hull.difference(obstacle)
    parts = polygon_parts(pocket)
    if not parts:
        return EMPTY
    best = max(parts, key=lambda p: p.intersection(assembled).area)
    return best


def _goal(obstacle, assembled, enlarged, cobs, goal_region, tolerance: float):
    """The goal region (the given one, or the pocket grown by the tolerance and eroded by the enlarged robot), the
    pocket, and the goal area the size difference rate is taken over."""
    scale = scene_scale(cobs, assembled)
    if goal_region is not None:
        given = check_polygonal(goal_region, "build_cspace.goal_region", UncertaintyError)
        goal = clean(given.difference(cobs), scale)
        if goal.is_empty:
            raise UncertaintyError(
                f"build_cspace.goal_region: expected a goal in free space, got one inside the C-obstacle "
                f"(area {given.area:.6g}, none of it collision-free)")
        return goal, EMPTY, _bounded_sum(goal, enlarged.nominal, "goal area").area
    pocket = _pocket(obstacle, assembled)
    grown = pocket.buffer(tolerance, join_style="round") if tolerance > 0 else pocket
    return clean(erode(grown, enlarged.region).difference(cobs), scale), pocket, float(pocket.area)


def _feasibility(goal, kernel, model: UncertaintyModel, tolerance: float) -> tuple[bool, str]:
    if goal.is_empty:
        return False, ("the goal region is empty: no collision-free placement keeps the robot, at every orientation "
                       f"within ±{model.orientation_uncertainty:.4g} rad, within {tolerance:.4g} of the pocket")
    if kernel.is_empty:
        return False, (f"the goal kernel is empty: no point of the goal region is {model.position_uncertainty:.4g} "
                       "(the position uncertainty r) away from its boundary")
    return True, "goal region and kernel are non-empty"


def build_cspace(inserting: Part, inserted: Part, inserted_pose: Pose | Sequence[float],
                 assembly_relative_pose: Pose | Sequence[float], model: UncertaintyModel, *,
                 goal_region: Polygon | MultiPolygon | None = None, goal_tolerance: float | None = None,
                 arc_tolerance: float | None = None, precision_threshold: float = 0.2) -> CSpace:
    """Build the C-space of the final push: enlarged robot, C-obstacle, goal region and kernel.

    Parameters
    ----------
    inserting : Part
        P1, the robot; its centroid is the reference point.
    inserted : Part
        P2, the obstacle.
    inserted_pose : Pose or (x, y, theta)
        P2's pose during the final push.
    assembly_relative_pose : Pose or (x, y, theta)
        P1's frame in P2's frame when assembled.
    model : UncertaintyModel
        ``r``, ``phi``, ``eps`` and ``mu``.
    goal_region : Polygon or MultiPolygon, optional
        A goal in C-space (reference points) replacing the default (module docstring).
    goal_tolerance : float, optional
        How far from fully home the robot may be and still count as assembled; defaults to 5 % of
        ``sqrt(S_p)``.
    arc_tolerance : float, optional
        Passed to :func:`enlarge_robot`.
    precision_threshold : float
        Threshold on delta between precise and gross assembly, in (0, 1).

    Returns
    -------
    CSpace
        A goal or kernel that comes out empty is a normal outcome: ``feasible`` is False and
        ``reason`` says why.

    Raises
    ------
    UncertaintyError
        When P1 overlaps P2 at the assembly pose, or ``goal_region`` is not a valid polygon or
        lies inside the C-obstacle.
    """
    if not isinstance(model, UncertaintyModel):
        raise UncertaintyError(f"build_cspace.model: expected an UncertaintyModel, got {type(model).__name__}")
    inserted_pose = Pose.coerce(inserted_pose)
    relative = Pose.coerce(assembly_relative_pose)
    assembled_pose = inserted_pose.compose(relative)
    obstacle = inserted.polygon_world(inserted_pose)
    assembled = inserting.polygon_world(assembled_pose)
    part_area = float(inserting.area)
    overlap = obstacle.intersection(assembled).area
    if overlap > 1e-9 * part_area:
        raise UncertaintyError(
            f"build_cspace.assembly_relative_pose: expected a pose where '{inserting.name}' only touches "
            f"'{inserted.name}', got an overlap of area {overlap:.6g} ({overlap / part_area:.3g} of S_p) at "
            f"{relative}"
        )
    theta = assembled_pose.theta
    q_assembly = inserting.centroid_world(assembled_pose)
    tolerance = (nonnegative(goal_tolerance, "build_cspace.goal_tolerance", UncertaintyError) if goal_tolerance is not None
                 else 0.05 * math.sqrt(part_area))
    threshold = positive(precision_threshold, "build_cspace.precision_threshold", UncertaintyError)
    if threshold >= 1.0:
        raise UncertaintyError(
            f"build_cspace.precision_threshold: expected a number in (0, 1), got {precision_threshold!r}")

    enlarged = enlarge_robot(inserting, theta, model.orientation_uncertainty, arc_tolerance=arc_tolerance)
    box_paper = paper_box(inserting, theta, model.orientation_uncertainty)
    cobs = c_obstacle(obstacle, enlarged.region)
    goal, pocket, goal_area = _goal(obstacle, assembled, enlarged, cobs, goal_region, tolerance)
    kernel = goal_kernel(goal, model.position_uncertainty, obstacles=cobs)
    delta = size_difference_rate(goal_area, part_area)
    feasible, reason = _feasibility(goal, kernel, model, tolerance)
    return CSpace(
        model=model,
        orientation=theta,
        assembly_reference=np.asarray(q_assembly, dtype=float),
        obstacle=obstacle,
        assembled=assembled,
        robot=enlarged.nominal,
        enlarged_robot=enlarged,
        paper_box=box_paper,
        c_obstacle=cobs,
        pocket=pocket,
        goal_region=goal,
        goal_kernel=kernel,
        goal_area=goal_area,
        part_area=part_area,
        size_difference_rate=delta,
        classification=classify_assembly(delta, threshold),
        threshold=threshold,
        goal_tolerance=tolerance,
        feasible=feasible,
        reason=reason,
    )
