"""Erdmann backprojection of a goal under the generalized damper, and the guarantee check.

Frames, units and symbols are in ``docs/conventions.md``. Everything here lives in the C-space of
the final push (reference-point positions, world frame) and takes and returns shapely geometries.

Motion model (Erdmann 1984; Latombe 1991, ch. 11). The commanded velocity direction is ``d``; at
every instant the actual direction may be any ``v`` in the cone ``K`` of half-angle ``eps`` about
``d``, chosen adversarially and changed at will. In free space the point moves along ``v``. On a
C-obstacle edge with outward normal ``n`` it

* sticks when some ``v`` of the cone lies in the negated friction cone, i.e. when the angle
  between ``d`` and ``-n`` is at most ``eps + atan(mu)``. With ``mu = 0`` that is the edge whose
  normal direction ``-n`` lies in the cone: the velocity ``v = -n`` is then admissible and has no
  tangential part. Such an edge is called *sticking*; an edge is *always sticking* when the whole
  cone lies in the friction cone;
* otherwise slides: every pressing ``v`` has a tangential part of the same sign, so the slide
  direction is fixed and has a positive component along ``d``; velocities that point away from
  the edge leave it.

At a vertex the reaction may be any direction of the convex hull of the adjacent edges' friction
cones, so the point may stick there when some admissible ``v`` pointing into the obstacle lies in
the negated hull (conservative at sharp convex corners hit head-on); otherwise it slides off
along an adjacent edge or leaves into free space. The motion ends on reaching the (closed) goal;
it fails when it sticks or leaves the workspace window, a box aligned with ``d`` that holds the
obstacles, the goal, and every point whose cone can still be caught by them.

Algorithm. Every motion advances along ``d``, so the *strong* backprojection (points from which
every admissible motion reaches the goal) is bounded by goal edges, obstacle edges, and segments
of rays from vertices in the directions ``-v_left`` and ``-v_right`` of the cone's extremes
(Erdmann). We therefore build the planar arrangement of exactly those segments (rays from every
obstacle and goal vertex, each stopped where it enters an obstacle) with shapely, and decide each
face by a graph search: nodes are free faces, contact pieces (arrangement edges on obstacle edges)
and contact vertices; an edge ``a -> b`` means some motion can pass from ``a`` to ``b`` (crossing a
ray edge in the one direction the cone allows, pressing on a piece, sliding along it to its end
vertex, leaving it, or moving off a vertex into a sector); sources are faces that can leave the
window, sticking pieces and sticking vertices. Bad nodes are those that reach a source; the
preimage is the union of the goal and the other free faces. Its boundary is made of the
arrangement's segments, so it is an exact polygon, not a sampled one: exact up to the snap
rounding that nodes the arrangement (a power-of-two grid about 1e-12 of the scene size).
Over-approximating the possible transitions can only shrink the preimage, so the result is
conservative even where the arrangement would miss a boundary. Directions within 1e-9 rad of a
cone extreme are treated as parallel to it.

Checks: the analytic channel (channel plus entry triangle ``c² / tan(eps)``) is matched to about
1e-13, and :mod:`fieldassembly.studies.uncertainty.pointrobot` finds no failing motion from inside the
preimage (``tests/test_uncertainty_backprojection.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from fieldassembly import validators
from fieldassembly.errors import UncertaintyError
from fieldassembly.geometry.polygons import check_polygonal, clean, rings_of, scene_scale
from fieldassembly.studies.uncertainty.arrangement import (
    _FREE,
    _GOAL,
    _Arrangement,
    _candidate_segments,
    _exit_graph,
    _failing,
    _label_boundary,
)
from fieldassembly.studies.uncertainty.cones import (
    BoundaryPiece,
    EdgeContact,
    _classify_edges,
    _Cone,
    _obstacles,
    _window,
)
from fieldassembly.validators import nonnegative, number

__all__ = ["Backprojection", "MAX_BACKPROJECTION_VERTICES", "backproject", "compute_backprojection", "direction_vector"]


# ----------------------------------------------------------------------------------------------
# Inputs
# ----------------------------------------------------------------------------------------------


def direction_vector(direction) -> np.ndarray:
    """The unit vector of a commanded direction given as an angle (rad) or a 2-vector.

    >>> direction_vector(0.0).tolist(), direction_vector([0, 2]).tolist()
    ([1.0, 0.0], [0.0, 1.0])
    """
    arr = np.asarray(direction, dtype=float) if not isinstance(direction, (int, float)) else None
    if arr is None or arr.ndim == 0:
        angle = number(direction, "direction", UncertaintyError)
        return np.array([math.cos(angle), math.sin(angle)])
    if arr.shape != (2,):
        raise UncertaintyError(f"direction: expected an angle or a 2-vector, got an array of shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise UncertaintyError(f"direction: expected finite components, got {arr.tolist()}")
    norm = float(np.hypot(*arr))
    if norm == 0.0:
        raise UncertaintyError("direction: expected a non-zero vector, got [0.0, 0.0]")
    return arr / norm


@dataclass(frozen=True)
class Backprojection:
    """The strong backprojection (preimage) of a goal, and how it was made.

    Attributes
    ----------
    preimage : Polygon or MultiPolygon
        Points from which every admissible motion reaches the goal (the goal included).
    goal : Polygon or MultiPolygon
        The goal actually used (the input minus the C-obstacle).
    obstacles : Polygon or MultiPolygon
        The C-obstacle.
    direction : (2,) array
        Unit commanded direction ``d``.
    cone_half_angle, friction : float
        ``eps`` and ``mu``.
    window : Polygon
        The workspace window; leaving it counts as failure.
    truncated : bool
        True when the window was cut short upstream (tiny cones), so the preimage may be cut too.
    boundary : tuple of BoundaryPiece
    edges : tuple of EdgeContact
        Classification of every C-obstacle edge.
    face_count : int
        Faces of the arrangement (a measure of the work done).
    """

    preimage: Polygon | MultiPolygon
    goal: Polygon | MultiPolygon
    obstacles: Polygon | MultiPolygon
    direction: np.ndarray
    cone_half_angle: float
    friction: float
    window: Polygon
    truncated: bool
    boundary: tuple[BoundaryPiece, ...]
    edges: tuple[EdgeContact, ...]
    face_count: int


MAX_BACKPROJECTION_VERTICES = 1500
"""Most vertices of the C-obstacle and goal together that :func:`backproject` takes (about 10 s there)."""


def backproject(goal, obstacles, direction, cone_half_angle: float, friction: float = 0.0) -> Backprojection:
    """Compute the preimage of ``goal`` with all its provenance; see :func:`compute_backprojection`.

    Returns
    -------
    Backprojection
    """
    eps = validators.cone_half_angle(cone_half_angle, "cone_half_angle (eps)", UncertaintyError)
    mu = nonnegative(friction, "friction (mu)", UncertaintyError)
    d = direction_vector(direction)
    obst = _obstacles(obstacles)
    goal_in = check_polygonal(goal, "goal", UncertaintyError)
    scale = scene_scale(obst, goal_in)
    goal_free = clean(goal_in.difference(obst), scale) if not obst.is_empty else goal_in
    if goal_free.is_empty:
        raise UncertaintyError(
            f"goal: expected a goal with collision-free area, got one inside the C-obstacle "
            f"(goal area {goal_in.area:.6g}, free area 0)")
    cone = _Cone(d, eps, math.atan(mu))
    window, truncated = _window(d, [obst, goal_free], eps, scale)
    if not obst.is_empty:
        shapely.prepare(obst)
    obst_rings = rings_of(obst)
    corners = sum(len(r) for r in obst_rings) + sum(len(r) for r in rings_of(goal_free))
    if corners > MAX_BACKPROJECTION_VERTICES:
        raise UncertaintyError(
            f"backprojection: the C-obstacle and the goal have {corners} vertices; the backprojection is limited to "
            f"{MAX_BACKPROJECTION_VERTICES} (its time grows with their square; docs/scenario.md, Limits): simplify "
            "the parts' outlines, or leave out the uncertainty section")
    origins = _candidate_segments(obst_rings, rings_of(goal_free), np.asarray(window.exterior.coords)[:-1], obst,
                                  cone, 1e-11 * scale)
    arr = _Arrangement(origins, obst, goal_free, scale)
    successors, bad = _exit_graph(arr, cone)
    failing = _failing(successors, bad)
    good = {fid for fid, kind in enumerate(arr.kinds)
            if kind == _GOAL or (kind == _FREE and ("face", fid) not in failing)}
    preimage = clean(shapely.unary_union([arr.faces[f] for f in sorted(good)]), scale)
    return Backprojection(
        preimage=preimage,
        goal=goal_free,
        obstacles=obst,
        direction=d,
        cone_half_angle=eps,
        friction=mu,
        window=window,
        truncated=truncated,
        boundary=_label_boundary(arr, good, cone),
        edges=_classify_edges(obst_rings, cone),
        face_count=len(arr.faces),
    )


def compute_backprojection(goal, obstacles, direction, cone_half_angle, friction=0.0):
    """The preimage of ``goal`` under a commanded direction with an uncertainty cone (Erdmann).

    Parameters
    ----------
    goal : Polygon or MultiPolygon
        The goal in C-space (for the final push, the goal kernel). Parts inside the C-obstacle
        are dropped.
    obstacles : Polygon, MultiPolygon, sequence of them, or None
        The C-obstacle(s).
    direction : float or (2,) array_like
        The commanded velocity direction: an angle in radians from the x-axis, or a non-zero
        vector (its length is ignored).
    cone_half_angle : float
        ``eps``, in ``[0, pi/2)`` (rad).
    friction : float
        Coulomb coefficient ``mu`` >= 0 of the C-obstacle edges; 0 is frictionless.

    Returns
    -------
    Polygon or MultiPolygon
        Points from which every motion with velocity in the cone reaches the goal under the
        generalized damper (the strong backprojection), goal included. Its edges are goal edges,
        obstacle edges and rays from vertices along the cone's extremes (module docstring);
        :func:`backproject` returns the same with each boundary piece labelled.

    Raises
    ------
    UncertaintyError
        For a negative or too wide cone (``eps >= pi/2``), negative friction, a zero or non-finite
        direction, an empty or invalid goal or obstacle, or a goal inside the C-obstacle.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> walls = box(-2, 0, -1, 5).union(box(1, 0, 2, 5)).union(box(-2, 5, 2, 6))
    >>> pre = compute_backprojection(box(-1, 4, 1, 5), walls, math.pi / 2, 0.25)
    >>> round(pre.area, 9) == round(2 * 5 + 1 / math.tan(0.25), 9)  # channel + entry triangle
    True
    """
    return backproject(goal, obstacles, direction, cone_half_angle, friction).preimage
