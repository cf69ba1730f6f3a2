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
1e-13, and :mod:`fieldassembly.uncertainty.pointrobot` finds no failing motion from inside the
preimage (``tests/test_uncertainty_backprojection.py``).
"""

from __future__ import annotations

import math
from collections import defaultdict, deque
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.strtree import STRtree

from fieldassembly.errors import UncertaintyError
from fieldassembly.geometry import angle_in_period, wrap_angle
from fieldassembly.polygons import as_polygonal, check_polygonal, clean, polygon_parts, rings_of, scene_scale
from fieldassembly.uncertainty.cspace import CSpace
from fieldassembly import validators
from fieldassembly.validators import nonnegative, number

__all__ = [
    "EdgeContact",
    "BoundaryPiece",
    "Backprojection",
    "backproject",
    "compute_backprojection",
    "Guarantee",
    "check_guarantee",
    "FinalPushAnalysis",
    "analyze_final_push",
    "direction_vector",
]

_TWO_PI = 2.0 * math.pi
_PARALLEL = 1e-9
"""Angular tolerance (rad): directions this close to a cone extreme count as parallel to it."""
_STICK = 1e-12
"""Angular slack (rad) in favour of sticking, so round-off never turns a sticking edge into a slide."""
_WINDOW_CAP = 1000.0
"""The window reaches at most this many scene sizes upstream (relevant only for tiny cones)."""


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


def _obstacles(obstacles) -> Polygon | MultiPolygon:
    if obstacles is None:
        return Polygon()
    if isinstance(obstacles, (list, tuple)):
        geoms = [check_polygonal(g, f"obstacles[{i}]", UncertaintyError) for i, g in enumerate(obstacles)]
        return as_polygonal(p for g in geoms for p in polygon_parts(g))
    return check_polygonal(obstacles, "obstacles", UncertaintyError, allow_empty=True)


def _segments(rings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    if not rings:
        return np.empty((0, 2)), np.empty((0, 2))
    a = np.vstack(rings)
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings])
    return a, b


# ----------------------------------------------------------------------------------------------
# Angles
# ----------------------------------------------------------------------------------------------


def _angle(v) -> float:
    return math.atan2(v[1], v[0])


class _Cone:
    """The velocity cone: center angle ``center``, half-angle ``half``, friction angle ``friction``."""

    def __init__(self, direction: np.ndarray, half: float, friction_angle: float):
        self.d = direction
        self.center = _angle(direction)
        self.half = half
        self.friction = friction_angle
        self.left = np.array([math.cos(self.center + half), math.sin(self.center + half)])
        self.right = np.array([math.cos(self.center - half), math.sin(self.center - half)])

    def pushes_along(self, normal_angle: float) -> bool:
        """Whether some ``v`` of the cone has ``v · n > 0`` (strictly, up to the parallel tolerance)."""
        return abs(wrap_angle(normal_angle - self.center)) - self.half < math.pi / 2 - _PARALLEL

    def sticks_on_edge(self, normal_angle: float) -> bool:
        """Whether some ``v`` lies in the negated friction cone of an edge with outward normal ``n``."""
        return abs(wrap_angle(normal_angle + math.pi - self.center)) <= self.half + self.friction + _STICK

    def always_sticks_on_edge(self, normal_angle: float) -> bool:
        return abs(wrap_angle(normal_angle + math.pi - self.center)) + self.half <= self.friction + _STICK

    def meets_open_sector(self, start: float, sweep: float, reverse: bool = False) -> bool:
        """Whether the cone (or its negation) meets the open sector ``(start, start + sweep)``."""
        lo = self.center - self.half + (math.pi if reverse else 0.0)
        o = angle_in_period(lo - start)
        width = 2.0 * self.half
        return (o < sweep - _PARALLEL and o + width > _PARALLEL) or (o + width > _TWO_PI + _PARALLEL)

    def within_closed_sector(self, start: float, sweep: float) -> list[tuple[float, float]]:
        """Arcs ``(a, w)`` of the cone that lie in the closed sector ``[start, start + sweep]``."""
        o = angle_in_period(self.center - self.half - start)
        width = 2.0 * self.half
        arcs = []
        for shift in (0.0, -_TWO_PI):
            lo = max(0.0, o + shift)
            hi = min(sweep, o + shift + width)
            if lo <= hi + _PARALLEL:
                arcs.append((start + lo, max(hi - lo, 0.0)))
        return arcs


def _arcs_meet(a1: float, w1: float, a2: float, w2: float, slack: float) -> bool:
    return angle_in_period(a2 - a1) <= w1 + slack or angle_in_period(a1 - a2) <= w2 + slack


def _arc_has_positive_dot(a: float, w: float, r: float) -> bool:
    """Whether some direction of the arc ``[a, a + w]`` has a positive component along angle ``r``."""
    if angle_in_period(r - a) <= w:
        return True
    gap = min(abs(wrap_angle(r - a)), abs(wrap_angle(r - a - w)))
    return gap < math.pi / 2 - _PARALLEL


def _vertex_reaction_arc(start: float, sweep: float, friction: float) -> tuple[float, float]:
    """Reaction directions at a vertex whose obstacle sector is ``[start, start + sweep]``.

    The normals of the two edges point out of the obstacle: ``start - pi/2`` and
    ``start + sweep + pi/2``. The hull of the two friction cones is the arc between them that does
    not contain the obstacle's directions, widened by ``atan(mu)`` on both sides.
    """
    if sweep <= math.pi:
        lo, width = start + sweep + math.pi / 2, math.pi - sweep
    else:
        lo, width = start - math.pi / 2, sweep - math.pi
    return lo - friction, min(width + 2.0 * friction, _TWO_PI)


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EdgeContact:
    """How the cone acts on one C-obstacle edge.

    Attributes
    ----------
    start, end : (2,) arrays
        The edge, with the obstacle on its left.
    normal : (2,) array
        Outward unit normal.
    kind : str
        ``"non-contact"`` (no admissible velocity presses on it), ``"sliding"``, ``"sticking"`` (some
        velocity sticks) or ``"always sticking"`` (every velocity sticks).
    slide_direction : (2,) array or None
        Unit direction of the slide on a sliding edge.
    """

    start: np.ndarray
    end: np.ndarray
    normal: np.ndarray
    kind: str
    slide_direction: np.ndarray | None


@dataclass(frozen=True)
class BoundaryPiece:
    """A segment of the preimage boundary and what it is made of.

    Attributes
    ----------
    start, end : (2,) arrays
    kind : str
        ``"goal edge"``, ``"obstacle edge"``, ``"ray"`` or ``"workspace bound"``.
    detail : str
        For a ray, its vertex and which extreme of the cone it follows; for an obstacle edge,
        its contact kind.
    vertex : (2,) array or None
        The vertex a ray comes from.
    """

    start: np.ndarray
    end: np.ndarray
    kind: str
    detail: str
    vertex: np.ndarray | None = None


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


# ----------------------------------------------------------------------------------------------
# The construction
# ----------------------------------------------------------------------------------------------


def _window(direction: np.ndarray, geometries, half: float, scale: float) -> tuple[Polygon, bool]:
    """A box aligned with ``d`` around everything, reaching upstream as far as a cone can be caught.

    A point whose cone is wider, at the scene's upstream end, than the scene's width ``L`` has a
    straight motion that misses everything, so no point lower than ``L / (2 tan eps)`` below the
    scene belongs to the preimage.
    """
    lateral = np.array([-direction[1], direction[0]])
    pts = np.vstack([np.asarray(p.exterior.coords) for g in geometries for p in polygon_parts(g)])
    w = pts @ lateral
    s = pts @ direction
    width = float(w.max() - w.min())
    margin = 0.05 * scale
    reach = width / (2.0 * math.tan(half)) if half > 0 else math.inf
    truncated = reach > _WINDOW_CAP * scale
    reach = min(reach, _WINDOW_CAP * scale)
    w0, w1 = w.min() - margin, w.max() + margin
    s0, s1 = s.min() - reach - margin, s.max() + margin
    corners = [(w0, s0), (w1, s0), (w1, s1), (w0, s1)]
    ring = [wi * lateral + si * direction for wi, si in corners]
    return shapely.orient_polygons(Polygon(ring)), truncated


def _ray_length(p: np.ndarray, u: np.ndarray, ea: np.ndarray, eb: np.ndarray, obstacles, window_a,
                window_b, tol: float) -> float:
    """Length of the ray ``p + t u`` before it enters an obstacle or leaves the window."""

    def crossings(a, b):
        w = b - a
        denom = u[0] * w[:, 1] - u[1] * w[:, 0]
        ap = a - p
        num_t = ap[:, 0] * w[:, 1] - ap[:, 1] * w[:, 0]
        num_s = ap[:, 0] * u[1] - ap[:, 1] * u[0]
        length = np.hypot(w[:, 0], w[:, 1])
        regular = np.abs(denom) > 1e-13 * length
        t = np.full(len(a), np.nan)
        s = np.full(len(a), np.nan)
        t[regular] = num_t[regular] / denom[regular]
        s[regular] = num_s[regular] / denom[regular]
        hit = regular & (s >= -1e-12) & (s <= 1 + 1e-12)
        out = list(t[hit])
        collinear = ~regular & (np.abs(num_s) <= 1e-12 * np.maximum(length, tol))
        if collinear.any():
            out += list((a[collinear] - p) @ u) + list((b[collinear] - p) @ u)
        return np.asarray(out, dtype=float)

    t_exit = crossings(window_a, window_b)
    t_exit = t_exit[t_exit > tol]
    t_max = float(t_exit.min()) if t_exit.size else 0.0
    if t_max <= tol:
        return 0.0
    if len(ea) == 0:
        return t_max
    ts = crossings(ea, eb)
    ts = np.sort(ts[(ts > tol) & (ts < t_max - tol)])
    breaks = [0.0]
    for t in ts:
        if t - breaks[-1] > tol:
            breaks.append(float(t))
    breaks.append(t_max)
    mids = 0.5 * (np.asarray(breaks[:-1]) + np.asarray(breaks[1:]))
    pts = p + mids[:, None] * u
    inside = shapely.contains_xy(obstacles, pts[:, 0], pts[:, 1])
    first = np.flatnonzero(inside)
    if first.size == 0:
        return t_max
    return breaks[int(first[0])]


def _classify_edges(rings: list[np.ndarray], cone: _Cone) -> tuple[EdgeContact, ...]:
    out = []
    for ring in rings:
        for a, b in zip(ring, np.roll(ring, -1, axis=0)):
            t = b - a
            length = float(np.hypot(*t))
            if length == 0.0:
                continue
            t = t / length
            n = np.array([t[1], -t[0]])
            na = _angle(n)
            if not cone.pushes_along(na + math.pi):
                out.append(EdgeContact(a.copy(), b.copy(), n, "non-contact", None))
            elif cone.always_sticks_on_edge(na):
                out.append(EdgeContact(a.copy(), b.copy(), n, "always sticking", None))
            elif cone.sticks_on_edge(na):
                out.append(EdgeContact(a.copy(), b.copy(), n, "sticking", None))
            else:
                out.append(EdgeContact(a.copy(), b.copy(), n, "sliding", _slide_direction(cone, n, t)))
    return tuple(out)


def _slide_direction(cone: _Cone, normal: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    # the pressing velocity closest to -n is a cone extreme (-n is outside the cone on a sliding
    # edge); every pressing velocity has a tangential part of its sign
    toward = wrap_angle(_angle(-normal) - cone.center)
    v = cone.left if toward > 0 else cone.right
    return tangent if float(v @ tangent) > 0 else -tangent


_FREE, _GOAL, _OBSTACLE = 0, 1, 2
_PRIORITY = {"goal edge": 0, "obstacle edge": 1, "ray": 2, "workspace bound": 3}


@dataclass(frozen=True)
class _Origin:
    """A candidate boundary segment: an obstacle, goal or window edge, or a ray from a vertex."""

    start: np.ndarray
    end: np.ndarray
    kind: str
    detail: str
    vertex: np.ndarray | None = None


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / denom, 0.0, 1.0)
    return np.hypot(*(p - a - t[:, None] * ab).T)


def _classify_faces(faces: list[Polygon], obstacles, goal, scale: float) -> list[int]:
    if not faces:
        return []
    arr = np.array(faces, dtype=object)
    reps = shapely.point_on_surface(arr)
    x, y = shapely.get_x(reps), shapely.get_y(reps)
    in_obst = shapely.contains_xy(obstacles, x, y) if not obstacles.is_empty else np.zeros(len(faces), bool)
    in_goal = shapely.contains_xy(goal, x, y)
    areas = shapely.area(arr)
    small = np.flatnonzero(areas < 1e-8 * scale * scale)
    if small.size:
        # slivers: a representative point may sit on a boundary; decide them by area instead
        if not obstacles.is_empty:
            in_obst[small] = shapely.area(shapely.intersection(arr[small], obstacles)) > 0.5 * areas[small]
        in_goal[small] = shapely.area(shapely.intersection(arr[small], goal)) > 0.5 * areas[small]
    return [_OBSTACLE if o else (_GOAL if g else _FREE) for o, g in zip(in_obst, in_goal)]


class _Arrangement:
    """Faces of the snap-rounded arrangement of the candidate segments, with edge provenance.

    Snap rounding (GEOS ``unary_union`` on a power-of-two grid about 1e-12 of the scene) nodes every
    T-junction, such as a ray ending on an obstacle edge, which plain floating-point noding can miss
    by 1e-17 and then drop as a dangle. Snapping bends edges by up to a grid cell, so every
    arrangement edge is matched back to the segments it lies on and takes their exact direction.
    An edge too short to be matched unambiguously carries every candidate direction, and the exit
    rules take the union over them, which can only add transitions (conservative).
    """

    def __init__(self, origins: list[_Origin], obstacles, goal, scale: float):
        self.origins = origins
        starts = np.array([o.start for o in origins])
        ends = np.array([o.end for o in origins])
        extent = float(np.abs(np.vstack([starts, ends])).max())
        # a power of two, so that integer and dyadic coordinates stay exactly where they are
        self.grid = 2.0 ** math.floor(math.log2(max(1e-12 * scale, 1e-15 * extent)))
        self.reach = 8.0 * self.grid
        lines = shapely.linestrings(np.stack([starts, ends], axis=1))
        noded = shapely.unary_union(lines, grid_size=self.grid)
        polys = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
        self.faces = [shapely.orient_polygons(f) for f in polys if f.area > 0.0]
        self.kinds = _classify_faces(self.faces, obstacles, goal, scale)
        self.owner: dict[tuple, int] = {}
        self.rings: list[list[list[tuple[float, float]]]] = []
        for fid, face in enumerate(self.faces):
            face_rings = []
            for ring in [face.exterior, *face.interiors]:
                pts = [tuple(map(float, c)) for c in np.asarray(ring.coords)[:-1]]
                face_rings.append(pts)
                for k in range(len(pts)):
                    self.owner[(pts[k], pts[(k + 1) % len(pts)])] = fid
            self.rings.append(face_rings)
        self._match(lines, starts, ends)
        self.sectors: dict[tuple, list[tuple[int, float, float, tuple, tuple]]] = defaultdict(list)
        for fid, face_rings in enumerate(self.rings):
            for pts in face_rings:
                m = len(pts)
                for k in range(m):
                    q, nxt, prev = pts[k], pts[(k + 1) % m], pts[k - 1]
                    start = self.angle(q, nxt)
                    sweep = angle_in_period(self.angle(q, prev) - start) or _TWO_PI
                    self.sectors[q].append((fid, start, sweep, nxt, prev))

    def _match(self, lines, starts: np.ndarray, ends: np.ndarray) -> None:
        keys = sorted({(a, b) if a < b else (b, a) for (a, b) in self.owner})
        a = np.array([k[0] for k in keys])
        b = np.array([k[1] for k in keys])
        tree = STRtree(lines)
        left, right = tree.query(shapely.points(0.5 * (a + b)), predicate="dwithin", distance=self.reach)
        gap = np.maximum(_point_segment_distance(a[left], starts[right], ends[right]),
                         _point_segment_distance(b[left], starts[right], ends[right]))
        keep = gap <= self.reach
        candidates: dict[int, list[tuple[float, int]]] = defaultdict(list)
        for i, j, g in zip(left[keep], right[keep], gap[keep]):
            candidates[int(i)].append((float(g), int(j)))
        self.matches: dict[tuple, list[int]] = {}
        self._angles: dict[tuple, list[float]] = {}
        for i, key in enumerate(keys):
            found = [j for _, j in sorted(candidates.get(i, []))]
            self.matches[key] = found
            chord = np.subtract(key[1], key[0])
            geometric = _angle(chord)
            oriented = []
            for j in found:
                u = ends[j] - starts[j]
                if float(u @ chord) < 0:
                    u = -u
                oriented.append(_angle(u))
            if found and float(np.hypot(*chord)) >= 1e3 * self.reach:
                self._angles[key] = oriented[:1]
            else:
                self._angles[key] = (oriented[:1] or [geometric]) + [geometric] + oriented[1:]

    def angles(self, a: tuple, b: tuple) -> list[float]:
        """Directions of the edge oriented ``a -> b``: the exact one first, then any alternatives."""
        if a < b:
            return self._angles[(a, b)]
        return [th + math.pi for th in self._angles[(b, a)]]

    def angle(self, a: tuple, b: tuple) -> float:
        return self.angles(a, b)[0]

    def origin_of(self, a: tuple, b: tuple) -> _Origin | None:
        found = self.matches[(a, b) if a < b else (b, a)]
        if not found:
            return None
        return self.origins[min(found, key=lambda j: _PRIORITY[self.origins[j].kind])]


def _candidate_segments(obst_rings, goal_rings, window_ring, obstacles, cone: _Cone, tol: float) -> list[_Origin]:
    ea, eb = _segments(obst_rings)
    ga, gb = _segments(goal_rings)
    wa, wb = _segments([window_ring])
    origins = [_Origin(a, b, "obstacle edge", "") for a, b in zip(ea, eb)]
    origins += [_Origin(a, b, "goal edge", "goal edge") for a, b in zip(ga, gb)]
    origins += [_Origin(a, b, "workspace bound", "edge of the workspace window") for a, b in zip(wa, wb)]
    vertices = np.unique(np.vstack([*obst_rings, *goal_rings]), axis=0)
    extremes = [("left", cone.left)] + ([("right", cone.right)] if cone.half > 0 else [])
    for p in vertices:
        for side, v in extremes:
            u = -v
            length = _ray_length(p, u, ea, eb, obstacles, wa, wb, tol)
            if length > tol:
                origins.append(_Origin(p, p + length * u, "ray",
                                       f"ray from vertex ({p[0]:.6g}, {p[1]:.6g}) along the cone's {side} extreme",
                                       p))
    return origins


def _exit_graph(arr: _Arrangement, cone: _Cone) -> tuple[dict, set]:
    """Transitions between free faces, contact pieces and contact vertices, and the failing sources."""
    kinds = arr.kinds
    successors: dict[object, set] = defaultdict(set)
    bad: set = set()
    pieces: dict[tuple, int] = {}
    contact_vertices = {q for q, secs in arr.sectors.items()
                        if any(kinds[s[0]] == _OBSTACLE for s in secs)
                        and any(kinds[s[0]] != _OBSTACLE for s in secs)}

    def crosses(a, b) -> bool:
        # some admissible velocity leaves the face on the left of a -> b through this edge
        return any(cone.pushes_along(th - math.pi / 2) for th in arr.angles(a, b))

    for fid, face_rings in enumerate(arr.rings):
        if kinds[fid] != _FREE:
            continue
        node = ("face", fid)
        for pts in face_rings:
            m = len(pts)
            for k in range(m):
                a, b = pts[k], pts[(k + 1) % m]
                other = arr.owner.get((b, a))
                if other is not None and kinds[other] == _GOAL:
                    continue
                if not crosses(a, b):
                    continue
                if other is None:
                    bad.add(node)                      # leaves the window
                elif kinds[other] == _FREE:
                    successors[node].add(("face", other))
                else:
                    key = ("piece", a, b)
                    pieces[key] = fid
                    successors[node].add(key)
            for k in range(m):
                q = pts[k]
                if q not in contact_vertices:
                    continue
                nxt, prev = pts[(k + 1) % m], pts[k - 1]
                start = arr.angle(q, nxt)
                sweep = angle_in_period(arr.angle(q, prev) - start) or _TWO_PI
                if cone.meets_open_sector(start, sweep, reverse=True):
                    successors[node].add(("vertex", q))

    goal_vertices = {q for q, secs in arr.sectors.items() if any(kinds[s[0]] == _GOAL for s in secs)}
    for q in contact_vertices:
        node = ("vertex", q)
        if q in goal_vertices:
            continue                                   # on the closed goal: done
        for fid, start, sweep, nxt, prev in arr.sectors[q]:
            if kinds[fid] == _FREE:
                if cone.meets_open_sector(start, sweep):
                    successors[node].add(("face", fid))
                continue
            if kinds[fid] != _OBSTACLE:
                continue
            arcs = cone.within_closed_sector(start, sweep)
            if not arcs:
                continue
            r_lo, r_w = _vertex_reaction_arc(start, sweep, cone.friction)
            if any(_arcs_meet(a + math.pi, w, r_lo, r_w, _STICK) for a, w in arcs):
                bad.add(node)
                break
            for along, free_edge in ((start, (nxt, q)), (start + sweep, (q, prev))):
                if not any(_arc_has_positive_dot(a, w, along) for a, w in arcs):
                    continue
                other = arr.owner.get(free_edge)
                if other is not None and kinds[other] == _FREE:
                    key = ("piece", *free_edge)
                    pieces[key] = other
                    successors[node].add(key)

    for key, fid in pieces.items():
        _, a, b = key
        directions = arr.angles(a, b)
        normals = [th + math.pi / 2 for th in directions]        # into the free face, on the left
        if any(cone.sticks_on_edge(na) for na in normals):
            bad.add(key)
            continue
        tangent = np.array([math.cos(directions[0]), math.sin(directions[0])])
        normal = np.array([-tangent[1], tangent[0]])
        slide = _slide_direction(cone, normal, tangent)
        successors[key].add(("vertex", b if float(slide @ tangent) > 0 else a))
        if any(cone.pushes_along(na) for na in normals):
            successors[key].add(("face", fid))
    return successors, bad


def _failing(successors: dict, bad: set) -> set:
    """Every node from which some transition chain reaches a failing source."""
    predecessors: dict[object, list] = defaultdict(list)
    for src, dsts in successors.items():
        for dst in dsts:
            predecessors[dst].append(src)
    failing = set(bad)
    queue = deque(bad)
    while queue:
        node = queue.popleft()
        for pred in predecessors.get(node, ()):
            if pred not in failing:
                failing.add(pred)
                queue.append(pred)
    return failing


def _label_boundary(arr: _Arrangement, good: set[int], cone: _Cone) -> tuple[BoundaryPiece, ...]:
    out = []
    for fid in good:
        for pts in arr.rings[fid]:
            m = len(pts)
            for k in range(m):
                a, b = pts[k], pts[(k + 1) % m]
                other = arr.owner.get((b, a))
                if other is not None and other in good:
                    continue
                start, end = np.array(a), np.array(b)
                origin = arr.origin_of(a, b)
                if origin is None:
                    out.append(BoundaryPiece(start, end, "obstacle edge", "boundary of the arrangement"))
                    continue
                detail = origin.detail
                if origin.kind == "obstacle edge":
                    # the good face is on the left of a -> b, so the obstacle's outward normal is the left normal
                    na = arr.angle(a, b) + math.pi / 2
                    if not cone.pushes_along(na + math.pi):
                        detail = "non-contact obstacle edge"
                    elif cone.sticks_on_edge(na):
                        detail = "sticking obstacle edge"
                    else:
                        detail = "sliding obstacle edge"
                vertex = None if origin.vertex is None else np.array(origin.vertex)
                out.append(BoundaryPiece(start, end, origin.kind, detail, vertex))
    return tuple(out)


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


# ----------------------------------------------------------------------------------------------
# Guarantee check
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Guarantee:
    """Whether the uncertainty disk about the start lies in the preimage.

    Attributes
    ----------
    guaranteed : bool
        The disk of radius ``radius`` about ``start`` is inside the preimage (section 4.2).
    margin : float
        Signed distance from the disk to the preimage boundary: the start's signed distance
        (positive inside) minus the radius. ``guaranteed`` iff ``margin >= 0``.
    start : (2,) array
    radius : float
    inside : bool
        Whether the start itself is in the preimage.
    distance : float
        Distance from the start to the preimage boundary.
    nearest_point : (2,) array or None
        Where the growing disk first touches the boundary.
    crossed : BoundaryPiece or None
        The boundary piece through that point: the one the disk would cross first.
    """

    guaranteed: bool
    margin: float
    start: np.ndarray
    radius: float
    inside: bool
    distance: float
    nearest_point: np.ndarray | None
    crossed: BoundaryPiece | None

    @property
    def crossed_kind(self) -> str:
        """``"goal edge"``, ``"obstacle edge"``, ``"ray"``, ``"workspace bound"`` or ``"none"``."""
        return self.crossed.kind if self.crossed is not None else "none"


def _boundary_pieces_of(geometry) -> tuple[BoundaryPiece, ...]:
    out = []
    for ring in rings_of(geometry):
        for a, b in zip(ring, np.roll(ring, -1, axis=0)):
            out.append(BoundaryPiece(a.copy(), b.copy(), "boundary", "unlabelled preimage boundary"))
    return tuple(out)


def check_guarantee(preimage, start, radius: float, *, obstacles=None) -> Guarantee:
    """Check whether the assembly is guaranteed: the disk of radius r about the start in the preimage.

    Parameters
    ----------
    preimage : Backprojection, Polygon or MultiPolygon
        A :class:`Backprojection` gives labelled boundary pieces and its C-obstacle; a bare
        geometry gives pieces labelled ``"boundary"``.
    start : (2,) array_like
        Nominal reference point at the start of the final push.
    radius : float
        The position uncertainty ``r`` >= 0.
    obstacles : Polygon or MultiPolygon, optional
        The C-obstacle, to reject a start inside it (taken from a :class:`Backprojection`).

    Returns
    -------
    Guarantee

    Raises
    ------
    UncertaintyError
        For a negative radius, a non-finite start, or a start inside the C-obstacle.
    """
    r = nonnegative(radius, "check_guarantee.radius (r)", UncertaintyError)
    p = np.asarray(start, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise UncertaintyError(f"check_guarantee.start: expected a finite point (x, y), got {start!r}")
    if isinstance(preimage, Backprojection):
        geometry, pieces = preimage.preimage, preimage.boundary
        obstacles = preimage.obstacles if obstacles is None else obstacles
    else:
        geometry = check_polygonal(preimage, "check_guarantee.preimage", UncertaintyError, allow_empty=True)
        pieces = _boundary_pieces_of(geometry)
    point = Point(p)
    if obstacles is not None and not obstacles.is_empty and obstacles.contains(point):
        depth = obstacles.boundary.distance(point)
        raise UncertaintyError(
            f"check_guarantee.start: expected a point outside the C-obstacle, got ({p[0]:.6g}, {p[1]:.6g}), "
            f"which lies inside it at depth {depth:.6g}")
    if geometry.is_empty:
        return Guarantee(False, -math.inf, p, r, False, math.inf, None, None)
    inside = bool(geometry.covers(point))
    distance = float(geometry.boundary.distance(point))
    margin = (distance if inside else -distance) - r
    crossed, nearest = None, None
    if pieces:
        a = np.array([pc.start for pc in pieces])
        b = np.array([pc.end for pc in pieces])
        ab = b - a
        denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / denom, 0.0, 1.0)
        foot = a + t[:, None] * ab
        dist = np.hypot(*(foot - p).T)
        i = int(np.argmin(dist))
        crossed, nearest = pieces[i], foot[i]
    return Guarantee(margin >= 0.0, margin, p, r, inside, distance, nearest, crossed)


# ----------------------------------------------------------------------------------------------
# The final push of an assembly
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FinalPushAnalysis:
    """Section 4.2 end to end: C-space, preimage of the goal kernel, and the guarantee.

    Attributes
    ----------
    cspace : CSpace
    backprojection : Backprojection or None
        None when the C-space has no usable goal kernel.
    guarantee : Guarantee or None
        None when no start was given or there is no preimage.
    guaranteed : bool
    reason : str
    """

    cspace: CSpace
    backprojection: Backprojection | None
    guarantee: Guarantee | None
    guaranteed: bool
    reason: str


def analyze_final_push(cspace: CSpace, direction, start=None) -> FinalPushAnalysis:
    """Backproject the goal kernel for the final push and check the start's uncertainty disk.

    Parameters
    ----------
    cspace : CSpace
        From :func:`fieldassembly.uncertainty.build_cspace`; its model supplies ``r``, ``eps``
        and ``mu``.
    direction : float or (2,) array_like
        Commanded push direction (angle in rad, or a vector).
    start : (2,) array_like, optional
        Nominal reference point (P1's centroid) at the start of the push.

    Returns
    -------
    FinalPushAnalysis
        An empty kernel or a disk outside the preimage is a normal outcome, explained in
        ``reason``.

    Raises
    ------
    UncertaintyError
        For a start inside the C-obstacle, or a bad direction.
    """
    if not cspace.feasible:
        return FinalPushAnalysis(cspace, None, None, False, cspace.reason)
    model = cspace.model
    bp = backproject(cspace.goal_kernel, cspace.c_obstacle, direction, model.velocity_uncertainty,
                     model.friction)
    if start is None:
        return FinalPushAnalysis(cspace, bp, None, False, "no start given: preimage only")
    guarantee = check_guarantee(bp, start, model.position_uncertainty)
    if guarantee.guaranteed:
        reason = (f"guaranteed: the uncertainty disk (r = {guarantee.radius:.4g}) lies in the preimage with "
                  f"margin {guarantee.margin:.4g}")
    else:
        reason = (f"not guaranteed: the uncertainty disk (r = {guarantee.radius:.4g}) crosses the preimage "
                  f"boundary ({guarantee.crossed_kind}"
                  f"{': ' + guarantee.crossed.detail if guarantee.crossed is not None else ''}) "
                  f"by {-guarantee.margin:.4g}")
    return FinalPushAnalysis(cspace, bp, guarantee, guarantee.guaranteed, reason)
