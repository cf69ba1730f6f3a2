"""The arrangement behind Erdmann's backprojection: faces of the C-obstacle's boundary segments, their exits under the commanded velocity cone, and the boundary's labels.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from collections import defaultdict, deque
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.strtree import STRtree

from fieldassembly.geometry import angle_in_period
from fieldassembly.studies.uncertainty.cones import (
    _STICK,
    _TWO_PI,
    BoundaryPiece,
    _angle,
    _arc_has_positive_dot,
    _arcs_meet,
    _Cone,
    _ray_length,
    _segments,
    _slide_direction,
    _vertex_reaction_arc,
)

__all__ = []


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
