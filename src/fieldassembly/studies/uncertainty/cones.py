"""Cones and sliding rules on the C-obstacle's boundary for Erdmann's backprojection: the commanded velocity cone, the friction cones at edges and vertices, and where a point slides.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from fieldassembly.errors import UncertaintyError
from fieldassembly.geometry import angle_in_period, wrap_angle
from fieldassembly.geometry.polygons import as_polygonal, check_polygonal, polygon_parts

__all__ = ["EdgeContact", "BoundaryPiece"]


_TWO_PI = 2.0 * math.pi
_PARALLEL = 1e-9
"""Angular tolerance (rad): directions this close to a cone extreme count as parallel to it."""
_STICK = 1e-12
"""Angular slack (rad) in favour of sticking, so round-off never turns a sticking edge into a slide."""
_WINDOW_CAP = 1000.0
"""The window reaches at most this many scene sizes upstream (relevant only for tiny cones)."""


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
