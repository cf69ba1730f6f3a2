"""A point robot under the generalized damper in C-space: the independent check of the preimage.

Frames, units and symbols are in ``docs/conventions.md``. The robot is the reference point of P1
moving among C-obstacles with a fixed velocity direction ``v`` (one sample of the uncertainty
cone). The simulation is event-driven: each leg is a straight segment, found by exact
segment–segment intersection, not by time stepping.

* In free space the point moves along ``v`` until it enters the goal (success), meets a C-obstacle
  edge, or leaves the bounding box (escape).
* On an edge with outward normal ``n`` it sticks when the angle between ``v`` and ``-n`` is at most
  ``atan(mu)``; otherwise it slides along the edge in the direction of ``v``'s tangential part,
  to the edge's end (or into the goal on the way).
* At a vertex, if ``v`` points into free space it flies on; if it points into the obstacle it
  sticks when ``-v`` lies in the hull of the two edges' friction cones, and otherwise slides away
  along the adjacent edge that ``v`` projects onto.

This shares no code with :mod:`fieldassembly.studies.uncertainty.backprojection`: it follows one motion
instead of reasoning about all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import UncertaintyError
from fieldassembly.geometry.polygons import rings_of
from fieldassembly.validators import nonnegative, number

__all__ = ["PointRobotRun", "PointRobotWorld", "simulate_point_robot", "sample_cone_directions"]


@dataclass(frozen=True)
class PointRobotRun:
    """One simulated motion.

    Attributes
    ----------
    outcome : str
        ``"goal"``, ``"stuck"``, ``"escaped"`` or ``"event limit"``.
    end : (2,) array
        Where the motion ended.
    path : (K, 2) array
        The polyline followed, start first.
    events : tuple of str
        One line per leg (flight, slide, stick, ...).
    """

    outcome: str
    end: np.ndarray
    path: np.ndarray
    events: tuple[str, ...]

    @property
    def reached_goal(self) -> bool:
        return self.outcome == "goal"


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / float(np.hypot(*v))


class PointRobotWorld:
    """C-obstacles, goal and box, prepared once for many runs.

    Parameters
    ----------
    obstacles : Polygon or MultiPolygon or None
        The C-obstacle (its interior is forbidden).
    goal : Polygon or MultiPolygon
        Reaching its closure ends the motion successfully.
    friction : float
        Coulomb coefficient mu >= 0.
    bounds : (xmin, ymin, xmax, ymax), optional
        Leaving this box is an escape; by default the scene's box grown by its size.
    """

    def __init__(self, obstacles, goal, friction: float = 0.0, bounds=None):
        self.obstacles = obstacles if obstacles is not None else Polygon()
        self.goal = goal
        self.friction_angle = math.atan(nonnegative(friction, "friction (mu)", UncertaintyError))
        rings = rings_of(self.obstacles)
        starts, ends = [], []
        self.vertex_edges: dict[tuple[float, float], list[tuple[int, int]]] = {}
        for ring in rings:
            m = len(ring)
            base = len(starts)
            for k in range(m):
                starts.append(ring[k])
                ends.append(ring[(k + 1) % m])
            for k in range(m):
                incoming, outgoing = base + (k - 1) % m, base + k
                self.vertex_edges.setdefault(tuple(map(float, ring[k])), []).append((incoming, outgoing))
        self.a = np.asarray(starts, dtype=float).reshape(-1, 2)
        self.b = np.asarray(ends, dtype=float).reshape(-1, 2)
        t = self.b - self.a
        lengths = np.hypot(t[:, 0], t[:, 1]) if len(t) else np.empty(0)
        self.tangent = t / lengths[:, None] if len(t) else t
        self.normal = np.stack([self.tangent[:, 1], -self.tangent[:, 0]], axis=1) if len(t) else t
        self.goal_a, self.goal_b = self._edges(rings_of(goal))
        scene = [g for g in (self.obstacles, goal) if g is not None and not g.is_empty]
        x0 = min(g.bounds[0] for g in scene)
        y0 = min(g.bounds[1] for g in scene)
        x1 = max(g.bounds[2] for g in scene)
        y1 = max(g.bounds[3] for g in scene)
        size = max(x1 - x0, y1 - y0)
        self.size = size
        self.tol = 1e-10 * size
        self.bounds = tuple(bounds) if bounds is not None else (x0 - size, y0 - size, x1 + size, y1 + size)
        if not self.obstacles.is_empty:
            shapely.prepare(self.obstacles)
        shapely.prepare(goal)

    @staticmethod
    def _edges(rings):
        if not rings:
            return np.empty((0, 2)), np.empty((0, 2))
        return np.vstack(rings), np.vstack([np.roll(r, -1, axis=0) for r in rings])

    # -- geometry queries -------------------------------------------------------------------

    def _in_goal(self, p) -> bool:
        return bool(shapely.intersects_xy(self.goal, p[0], p[1]))

    def _first_goal_entry(self, p, u, limit) -> float | None:
        """Smallest ``t`` in ``[0, limit]`` with ``p + t u`` in the goal."""
        if self._in_goal(p):
            return 0.0
        w = self.goal_b - self.goal_a
        denom = u[0] * w[:, 1] - u[1] * w[:, 0]
        ap = self.goal_a - p
        ok = np.abs(denom) > 1e-15
        t = np.where(ok, (ap[:, 0] * w[:, 1] - ap[:, 1] * w[:, 0]) / np.where(ok, denom, 1.0), np.inf)
        s = np.where(ok, (ap[:, 0] * u[1] - ap[:, 1] * u[0]) / np.where(ok, denom, 1.0), -1.0)
        hit = ok & (s >= -1e-12) & (s <= 1 + 1e-12) & (t >= -self.tol) & (t <= limit + self.tol)
        if not hit.any():
            return None
        return max(float(t[hit].min()), 0.0)

    def _first_obstacle_hit(self, p, u) -> tuple[float, int, float] | None:
        """First edge the ray enters through: ``(t, edge, s)`` with ``s`` along the edge."""
        if len(self.a) == 0:
            return None
        w = self.b - self.a
        denom = u[0] * w[:, 1] - u[1] * w[:, 0]
        ap = self.a - p
        ok = np.abs(denom) > 1e-15
        safe = np.where(ok, denom, 1.0)
        t = (ap[:, 0] * w[:, 1] - ap[:, 1] * w[:, 0]) / safe
        s = (ap[:, 0] * u[1] - ap[:, 1] * u[0]) / safe
        entering = (self.normal @ u) < 0.0
        hit = ok & entering & (s >= -1e-12) & (s <= 1 + 1e-12) & (t > self.tol)
        if not hit.any():
            return None
        i = int(np.flatnonzero(hit)[np.argmin(t[hit])])
        return float(t[i]), i, float(s[i])

    def _box_exit(self, p, u) -> float:
        x0, y0, x1, y1 = self.bounds
        ts = []
        for c, lo, hi in ((0, x0, x1), (1, y0, y1)):
            if u[c] > 0:
                ts.append((hi - p[c]) / u[c])
            elif u[c] < 0:
                ts.append((lo - p[c]) / u[c])
        return max(min(ts), 0.0)

    # -- contact rules ----------------------------------------------------------------------

    def _sticks_on_edge(self, i: int, v) -> bool:
        cos_angle = float(-self.normal[i] @ v)
        return cos_angle >= math.cos(self.friction_angle) - 1e-12

    def _vertex_step(self, q, v):
        """At vertex ``q``: ``("free",)``, ``("stuck",)`` or ``("slide", edge, toward_end)``."""
        key = (float(q[0]), float(q[1]))
        for incoming, outgoing in self.vertex_edges.get(key, []):
            r_out = self.tangent[outgoing]
            r_in = -self.tangent[incoming]
            start = math.atan2(r_out[1], r_out[0])
            sweep = (math.atan2(r_in[1], r_in[0]) - start) % (2 * math.pi)
            rel = (math.atan2(v[1], v[0]) - start) % (2 * math.pi)
            if not (1e-12 < rel < sweep - 1e-12):
                continue
            # v points into the obstacle at q
            n_a, n_b = self.normal[outgoing], self.normal[incoming]
            if self._in_reaction_hull(-v, n_a, n_b, sweep):
                return ("stuck",)
            d_out, d_in = float(v @ r_out), float(v @ r_in)
            if max(d_out, d_in) <= 0.0:
                return ("stuck",)
            if d_out >= d_in:
                return ("stuck",) if self._sticks_on_edge(outgoing, v) else ("slide", outgoing, True)
            return ("stuck",) if self._sticks_on_edge(incoming, v) else ("slide", incoming, False)
        return ("free",)

    def _in_reaction_hull(self, w, n_a, n_b, sweep: float) -> bool:
        """Whether ``w`` lies in the hull of the friction cones about ``n_a`` and ``n_b``."""
        phi = self.friction_angle
        # the hull is the arc from n_b to n_a (convex corner) or from n_a to n_b (reflex corner)
        # that avoids the obstacle, widened by phi on both sides
        lo, hi = (n_b, n_a) if sweep <= math.pi else (n_a, n_b)
        lo_angle = math.atan2(lo[1], lo[0]) - phi
        width = ((math.atan2(hi[1], hi[0]) - math.atan2(lo[1], lo[0])) % (2 * math.pi)) + 2 * phi
        if width >= 2 * math.pi:
            return True
        rel = (math.atan2(w[1], w[0]) - lo_angle) % (2 * math.pi)
        return rel <= width + 1e-12 or rel >= 2 * math.pi - 1e-12

    # -- the motion -------------------------------------------------------------------------

    def run(self, start, velocity, max_events: int = 500) -> PointRobotRun:
        """Simulate from ``start`` with velocity direction ``velocity`` (angle or vector).

        Raises
        ------
        UncertaintyError
            For a start inside the C-obstacle or a zero direction.
        """
        p = np.asarray(start, dtype=float)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise UncertaintyError(f"simulate_point_robot.start: expected a finite point (x, y), got {start!r}")
        if np.ndim(velocity) == 0:
            angle = number(velocity, "simulate_point_robot.velocity", UncertaintyError)
            v = np.array([math.cos(angle), math.sin(angle)])
        else:
            v = np.asarray(velocity, dtype=float)
            if v.shape != (2,) or not np.all(np.isfinite(v)) or not np.any(v):
                raise UncertaintyError(
                    f"simulate_point_robot.velocity: expected an angle or a non-zero 2-vector, got {velocity!r}")
            v = _unit(v)
        if not self.obstacles.is_empty and self.obstacles.contains(shapely.Point(p)):
            raise UncertaintyError(
                f"simulate_point_robot.start: expected a point outside the C-obstacle, got ({p[0]:.6g}, {p[1]:.6g})")
        path = [p.copy()]
        events: list[str] = []
        for _ in range(max_events):
            hit = self._first_obstacle_hit(p, v)
            t_box = self._box_exit(p, v)
            t_stop = min(hit[0], t_box) if hit is not None else t_box
            t_goal = self._first_goal_entry(p, v, t_stop)
            if t_goal is not None:
                p = p + t_goal * v
                path.append(p)
                events.append("flight into the goal")
                return PointRobotRun("goal", p, np.asarray(path), tuple(events))
            if hit is None or t_box < hit[0]:
                p = p + t_box * v
                path.append(p)
                events.append("flight out of the box")
                return PointRobotRun("escaped", p, np.asarray(path), tuple(events))
            t, i, s = hit
            at_start = s * float(np.hypot(*(self.b[i] - self.a[i]))) <= self.tol
            at_end = (1.0 - s) * float(np.hypot(*(self.b[i] - self.a[i]))) <= self.tol
            if at_start or at_end:
                p = (self.a[i] if at_start else self.b[i]).copy()
                path.append(p)
                events.append(f"flight to vertex ({p[0]:.6g}, {p[1]:.6g})")
                step = self._vertex_step(p, v)
            else:
                p = p + t * v
                path.append(p)
                events.append(f"flight to edge {i}")
                if self._sticks_on_edge(i, v):
                    events.append(f"stick on edge {i}")
                    return PointRobotRun("stuck", p, np.asarray(path), tuple(events))
                step = ("slide", i, float(v @ self.tangent[i]) > 0)
            while step[0] == "slide":
                _, i, forward = step
                target = self.b[i] if forward else self.a[i]
                seg = target - p
                length = float(np.hypot(*seg))
                if length > self.tol:
                    u = seg / length
                    t_goal = self._first_goal_entry(p, u, length)
                    if t_goal is not None:
                        p = p + t_goal * u
                        path.append(p)
                        events.append(f"slide on edge {i} into the goal")
                        return PointRobotRun("goal", p, np.asarray(path), tuple(events))
                p = target.copy()
                path.append(p)
                events.append(f"slide on edge {i} to ({p[0]:.6g}, {p[1]:.6g})")
                if self._in_goal(p):
                    return PointRobotRun("goal", p, np.asarray(path), tuple(events))
                step = self._vertex_step(p, v)
            if step[0] == "stuck":
                events.append(f"stick at vertex ({p[0]:.6g}, {p[1]:.6g})")
                return PointRobotRun("stuck", p, np.asarray(path), tuple(events))
        return PointRobotRun("event limit", p, np.asarray(path), tuple(events))


def simulate_point_robot(start, velocity, obstacles, goal, friction: float = 0.0, *, bounds=None,
                         max_events: int = 500) -> PointRobotRun:
    """Simulate one damper motion of a point robot in C-space (see the module docstring).

    Parameters
    ----------
    start : (2,) array_like
        Start point, outside the C-obstacle's interior.
    velocity : float or (2,) array_like
        The fixed velocity direction: an angle (rad) or a non-zero vector.
    obstacles : Polygon or MultiPolygon or None
    goal : Polygon or MultiPolygon
    friction : float
        mu >= 0.
    bounds : (xmin, ymin, xmax, ymax), optional
        Escape box.
    max_events : int
        Safety cap on the number of legs.

    Returns
    -------
    PointRobotRun

    Examples
    --------
    >>> from shapely.geometry import box
    >>> run = simulate_point_robot((0.5, -1), (0.2, 1), box(-2, 0, -1, 3).union(box(1, 0, 2, 3)), box(-1, 2, 1, 3))
    >>> run.outcome
    'goal'
    """
    world = PointRobotWorld(obstacles, goal, friction, bounds)
    return world.run(start, velocity, max_events)


def sample_cone_directions(direction, cone_half_angle: float, count: int, rng: np.random.Generator,
                           *, include_extremes: bool = False) -> np.ndarray:
    """``count`` unit vectors with angles uniform in the cone (optionally its two extremes first)."""
    d = np.asarray(direction, dtype=float)
    center = float(d) if d.ndim == 0 else math.atan2(d[1], d[0])
    half = nonnegative(cone_half_angle, "sample_cone_directions.cone_half_angle", UncertaintyError)
    angles = center + rng.uniform(-half, half, size=count)
    if include_extremes:
        angles = np.concatenate([[center - half, center + half], angles])
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)
