"""Polygon operations beyond moments and clipping: decomposition, Minkowski sums, sweeps, symmetry.

Conventions: ``docs/conventions.md``. Everything here works on shapely polygons or on open rings
((N, 2) arrays), and is exact up to rounding:

* :func:`convex_decomposition` — Hertel–Mehlhorn: a constrained Delaunay triangulation, then greedy
  removal of diagonals whose removal keeps both sides convex (at most four times the optimal count).
  Only the polygon's own vertices are used, so every boundary edge stays whole in exactly one piece
  (what a contact engine needs: a seam on a sliding face makes parts catch on it, docs/contact.md);
* :func:`minkowski_sum_convex`, :func:`minkowski_sum` — edges merged by angle, then a union over
  convex pairs (pyclipper's sums return only the swept boundary, docs/notes.md);
* :func:`swept_translation` — the area a polygon sweeps when translated;
* :func:`radial_integrals` — exact area integrals of the distance to a point (edge integrals by the
  divergence theorem);
* :func:`rotational_symmetry`, :func:`hull_symmetry`, :func:`pivot_point`;
* small shapely helpers shared by the C-space and backprojection code: :func:`polygon_parts`,
  :func:`as_polygonal`, :func:`clean`, :func:`scene_scale`, :func:`check_polygonal`,
  :func:`rings_of`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import shapely
from scipy import optimize
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from fieldassembly.errors import FieldAssemblyError, InvalidGeometryError
from fieldassembly.geometry.moments import signed_area
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import rotation_matrix

__all__ = [
    "EMPTY",
    "drop_collinear",
    "is_convex",
    "convex_decomposition",
    "polygon_parts",
    "as_polygonal",
    "clean",
    "scene_scale",
    "check_polygonal",
    "rings_of",
    "minkowski_sum_convex",
    "minkowski_sum",
    "swept_translation",
    "extents",
    "RadialIntegrals",
    "radial_integrals",
    "rotational_symmetry",
    "hull_symmetry",
    "pivot_point",
]

EMPTY = Polygon()
"""The empty polygon."""


def _cross2(u: np.ndarray, v: np.ndarray) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def drop_collinear(ring: np.ndarray, rel: float = 1e-12) -> np.ndarray:
    """Remove repeated vertices, and vertices where an open ring runs straight on, from ``ring``.

    A vertex runs straight on when its two edges turn by less than ``rel`` (relative) and do not fold
    back. Each round removes, at once, every other vertex of each run of such vertices (never two
    neighbours, whose tests depend on each other), until none is left or three vertices remain: a
    few vectorized rounds even for a ring of thousands of collinear vertices.
    """
    pts = np.asarray(ring, dtype=float).reshape(-1, 2)
    if len(pts) > 1:
        pts = pts[np.r_[True, np.any(pts[1:] != pts[:-1], axis=1)]]
    if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    while len(pts) > 3:
        u = pts - np.roll(pts, 1, axis=0)
        v = np.roll(pts, -1, axis=0) - pts
        cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
        straight = (np.abs(cross) <= rel * np.hypot(u[:, 0], u[:, 1]) * np.hypot(v[:, 0], v[:, 1])) & \
            (np.einsum("ij,ij->i", u, v) >= 0)
        if not straight.any():
            break
        drop = _every_other(straight)
        excess = int(drop.sum()) - (len(pts) - 3)
        if excess > 0:
            drop[np.flatnonzero(drop)[-excess:]] = False
        pts = pts[~drop]
    return pts


def _every_other(flags: np.ndarray) -> np.ndarray:
    """Every other element (the first, third, ...) of each cyclic run of True in ``flags``."""
    n = len(flags)
    if flags.all():
        return np.arange(n) % 2 == 0 if n % 2 == 0 else np.arange(n) % 2 == 1
    shift = int(np.argmin(flags))            # a False element: no run wraps past the start of the rotation
    f = np.roll(flags, -shift)
    index = np.arange(n)
    starts = f & ~np.r_[False, f[:-1]]
    run_start = np.maximum.accumulate(np.where(starts, index, 0))
    return np.roll(f & ((index - run_start) % 2 == 0), shift)


def is_convex(ring: np.ndarray) -> bool:
    """Whether an open ring is counter-clockwise and convex.

    No right turn (beyond a relative 1e-12), and the turns add up to one full turn: a spike, a
    turn of almost pi that folds back, passes the first test alone.
    """
    e = np.roll(ring, -1, axis=0) - ring
    f = np.roll(e, -1, axis=0)
    cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    dot = np.einsum("ij,ij->i", e, f)
    scale = np.hypot(e[:, 0], e[:, 1]) * np.hypot(f[:, 0], f[:, 1])
    if np.any(cross < -1e-12 * scale):
        return False
    return abs(float(np.arctan2(cross, dot).sum()) - 2.0 * math.pi) <= 1e-9


def _hertel_mehlhorn(polygon: Polygon) -> list[np.ndarray]:
    triangles = shapely.constrained_delaunay_triangles(polygon)
    index: dict[tuple[float, float], int] = {}
    coords: list[np.ndarray] = []

    def vid(xy) -> int:
        key = (float(xy[0]), float(xy[1]))
        if key not in index:
            index[key] = len(coords)
            coords.append(np.array(key))
        return index[key]

    pieces: dict[int, list[int]] = {}
    floor = 1e-14 * polygon.area
    for tri in triangles.geoms:
        if tri.area <= floor:
            continue
        ring = np.asarray(tri.exterior.coords)[:3]
        ids = [vid(p) for p in ring]
        a, b, c = (coords[i] for i in ids)
        if _cross2(b - a, c - a) < 0:
            ids.reverse()
        pieces[len(pieces)] = ids
    owner: dict[tuple[int, int], int] = {}
    for pid, ids in pieces.items():
        for k in range(3):
            owner[(ids[k], ids[(k + 1) % 3])] = pid

    diagonals = [(i, j) for (i, j) in list(owner) if i < j and (j, i) in owner]
    for i, j in diagonals:
        if (i, j) not in owner or (j, i) not in owner:
            continue
        pa, pb = owner[(i, j)], owner[(j, i)]
        if pa == pb:
            continue
        a, b = pieces[pa], pieces[pb]
        ka = a.index(j)
        a_rot = a[ka:] + a[:ka]          # j ... i
        kb = b.index(i)
        b_rot = b[kb:] + b[:kb]          # i ... j
        merged = a_rot + b_rot[1:-1]
        if not is_convex(np.array([coords[k] for k in merged])):
            continue
        for k in range(len(b)):
            owner[(b[k], b[(k + 1) % len(b)])] = pa
        del owner[(i, j)], owner[(j, i)]
        pieces[pa] = merged
        del pieces[pb]
    out = [drop_collinear(np.array([coords[i] for i in ids])) for ids in pieces.values()]
    if abs(sum(signed_area(p) for p in out) - polygon.area) > 1e-9 * polygon.area:
        # the triangulation of nearly collinear chains can leave flat, overlapping triangles;
        # the plain triangles still tile the polygon
        return [np.asarray(t.exterior.coords)[:3] for t in triangles.geoms if t.area > floor]
    return out


def polygon_parts(geometry: BaseGeometry | None) -> list[Polygon]:
    """The non-empty polygons of a (multi)polygon or collection, dropping lines and points."""
    if geometry is None or geometry.is_empty:
        return []
    if isinstance(geometry, Polygon):
        return [geometry]
    if hasattr(geometry, "geoms"):
        return [p for g in geometry.geoms for p in polygon_parts(g)]
    return []


def convex_decomposition(geometry: Polygon | MultiPolygon) -> list[np.ndarray]:
    """Split a polygon (holes allowed) into convex pieces by Hertel–Mehlhorn.

    Parameters
    ----------
    geometry : Polygon or MultiPolygon

    Returns
    -------
    list of (N, 2) arrays
        Counter-clockwise, open, convex rings whose union is the input and whose interiors are
        disjoint. A convex input comes back as one piece. Only the input's own vertices are used,
        so no boundary edge is split.

    >>> len(convex_decomposition(Polygon([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])))
    2
    """
    out: list[np.ndarray] = []
    for poly in polygon_parts(geometry):
        poly = shapely.orient_polygons(poly)
        if not poly.interiors:
            ring = drop_collinear(np.asarray(poly.exterior.coords)[:-1])
            if abs(poly.area - poly.convex_hull.area) <= 1e-14 * poly.area and is_convex(ring):
                out.append(ring)
                continue
        out.extend(_hertel_mehlhorn(poly))
    return [p for p in out if len(p) >= 3]


def as_polygonal(polygons: Iterable[Polygon]) -> Polygon | MultiPolygon:
    """The union of some polygons as one Polygon or MultiPolygon (:data:`EMPTY` when there is none)."""
    polys = [p for p in polygons if not p.is_empty and p.area > 0.0]
    if not polys:
        return EMPTY
    parts = polygon_parts(shapely.unary_union(polys))
    if len(parts) == 1:
        return parts[0]
    return MultiPolygon(parts) if parts else EMPTY


def clean(geometry: BaseGeometry, scale: float) -> Polygon | MultiPolygon:
    """Keep the polygonal parts larger than a sliver (area above 1e-12 of ``scale²``)."""
    floor = 1e-12 * scale * scale
    return as_polygonal(p for p in polygon_parts(geometry) if p.area > floor)


def scene_scale(*geometries: BaseGeometry | None) -> float:
    """The larger side of the bounding box of some geometries (1 when all are empty)."""
    xs, ys = [], []
    for g in geometries:
        if g is None or g.is_empty:
            continue
        x0, y0, x1, y1 = g.bounds
        xs += [x0, x1]
        ys += [y0, y1]
    if not xs:
        return 1.0
    return max(max(xs) - min(xs), max(ys) - min(ys), 1e-300)


def check_polygonal(geometry, where: str, error: type[FieldAssemblyError] = InvalidGeometryError, *,
                    allow_empty: bool = False) -> Polygon | MultiPolygon:
    """A valid shapely (multi)polygon, or ``error`` saying what came instead."""
    if not isinstance(geometry, BaseGeometry):
        raise error(f"{where}: expected a shapely Polygon or MultiPolygon, got {type(geometry).__name__}")
    if geometry.is_empty:
        if allow_empty:
            return EMPTY
        raise error(f"{where}: expected a non-empty polygon, got an empty geometry")
    if not isinstance(geometry, (Polygon, MultiPolygon)):
        polys = polygon_parts(geometry)
        if not polys:
            raise error(f"{where}: expected a shapely Polygon or MultiPolygon, got a {geometry.geom_type}")
        geometry = as_polygonal(polys)
    if not geometry.is_valid:
        raise error(f"{where}: expected a valid polygon, got {shapely.is_valid_reason(geometry)}")
    if geometry.area <= 0.0 and not allow_empty:
        raise error(f"{where}: expected a polygon with positive area, got area {geometry.area!r}")
    return geometry


def rings_of(geometry: BaseGeometry | None) -> list[np.ndarray]:
    """Open rings of a polygonal geometry, oriented so that the region lies on their left.

    Shells come counter-clockwise and holes clockwise; lines and points are dropped.
    """
    out = []
    for poly in polygon_parts(geometry):
        poly = shapely.orient_polygons(poly)
        out.append(np.asarray(poly.exterior.coords)[:-1])
        out.extend(np.asarray(r.coords)[:-1] for r in poly.interiors)
    return out


def _convex_ccw(points: np.ndarray) -> np.ndarray:
    ring = drop_collinear(np.asarray(points, dtype=float))
    if len(ring) >= 3 and signed_area(ring) < 0:
        ring = ring[::-1]
    start = min(range(len(ring)), key=lambda i: (ring[i, 1], ring[i, 0]))
    return np.roll(ring, -start, axis=0)


def minkowski_sum_convex(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact Minkowski sum of two convex polygons by merging their edges by angle.

    Parameters
    ----------
    a, b : (N, 2), (M, 2) arrays
        Convex rings, either orientation.

    Returns
    -------
    (K, 2) array
        The counter-clockwise ring of ``{p + q}``, K <= N + M.

    >>> minkowski_sum_convex([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 0], [2, 0], [0, 1]]).tolist()
    [[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 2.0], [0.0, 2.0]]
    """
    p = _convex_ccw(a)
    q = _convex_ccw(b)
    n, m = len(p), len(q)
    p_ext = np.vstack([p, p[:1]])
    q_ext = np.vstack([q, q[:1]])
    out = []
    i = j = 0
    while i < n or j < m:
        out.append(p[i % n] + q[j % m])
        if i == n:
            j += 1
            continue
        if j == m:
            i += 1
            continue
        turn = _cross2(p_ext[i + 1] - p_ext[i], q_ext[j + 1] - q_ext[j])
        if turn > 0:
            i += 1
        elif turn < 0:
            j += 1
        else:
            i += 1
            j += 1
    return drop_collinear(np.asarray(out))


def minkowski_sum(a: Polygon | MultiPolygon, b: Polygon | MultiPolygon,
                  max_pairs: int | None = None) -> Polygon | MultiPolygon:
    """``{p + q : p in a, q in b}`` for polygons, convex or not, with or without holes.

    Each operand is decomposed by :func:`convex_decomposition`, every convex pair is summed (as
    :func:`minkowski_sum_convex` would), and the sums are unioned. The work grows with the number of
    pairs, the product of the two piece counts.

    Raises
    ------
    InvalidGeometryError
        More than ``max_pairs`` convex pairs (when a budget is given).
    """
    pieces_a = convex_decomposition(a)
    pieces_b = convex_decomposition(b)
    if max_pairs is not None and len(pieces_a) * len(pieces_b) > max_pairs:
        raise InvalidGeometryError(f"a Minkowski sum of {len(pieces_a)} x {len(pieces_b)} convex pieces: "
                                   f"{len(pieces_a) * len(pieces_b)} pairs, more than the budget of {max_pairs}")
    # the sum of two convex pieces is the convex hull of their vertex sums (the same set as
    # minkowski_sum_convex's merged edges): every pair's hull is taken at once by GEOS, in batches
    # of about _SUM_BATCH points, instead of pair by pair in Python
    b_points = np.concatenate(pieces_b)
    b_sizes = np.array([len(p) for p in pieces_b])
    b_owner = np.repeat(np.arange(len(pieces_b)), b_sizes)
    per_a = max(1, _SUM_BATCH // max(len(b_points), 1))
    sums = []
    for first in range(0, len(pieces_a), per_a):
        batch = pieces_a[first:first + per_a]
        points, owners = [], []
        for k, pa in enumerate(batch):
            points.append((b_points[:, None, :] + pa[None, :, :]).reshape(-1, 2))
            owners.append(np.repeat(b_owner + k * len(pieces_b), len(pa)))
        hulls = shapely.convex_hull(shapely.multipoints(np.concatenate(points), indices=np.concatenate(owners)))
        sums.append(shapely.union_all([h for h in hulls if isinstance(h, Polygon) and h.area > 0.0]))
    return clean(shapely.unary_union(sums), scene_scale(a, b))


_SUM_BATCH = 500_000
"""Vertex sums per batch of :func:`minkowski_sum` (8 MB of coordinates; each batch is unioned at once)."""


def swept_translation(polygon: Polygon, delta) -> Polygon:
    """Area swept by a polygon translated by ``delta``: union over its triangles of hull(t ∪ t + delta)."""
    dx, dy = (float(v) for v in np.asarray(delta, dtype=float).reshape(2))
    tris = shapely.constrained_delaunay_triangles(polygon)
    moved = [shapely.convex_hull(shapely.union(t, affinity.translate(t, dx, dy))) for t in tris.geoms]
    return shapely.union_all(moved)


def extents(part: Part, theta: float) -> tuple[float, float, float, float]:
    """``(dxmin, dxmax, dymin, dymax)`` of the shell about the centroid, for a part turned by theta."""
    rel = (part.vertices_local - part.centroid) @ rotation_matrix(theta).T
    return float(rel[:, 0].min()), float(rel[:, 0].max()), float(rel[:, 1].min()), float(rel[:, 1].max())


@dataclass(frozen=True)
class RadialIntegrals:
    """Area integrals of the distance to a point ``q`` over a polygonal region.

    Attributes
    ----------
    distance : float
        ``∫ |p - q| dA`` (length³).
    direction : (2,) array
        ``∫ (p - q)/|p - q| dA`` (length²); ``-beta`` times it is the force of :class:`~fieldassembly.physics.fields.UnitRadial`.
    jacobian : (2, 2) array
        ``d direction / d q = -∫ Hess|p - q| dA``; its negative is positive semi-definite.
    """

    distance: float
    direction: np.ndarray
    jacobian: np.ndarray


def _edges(rings: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    starts = np.concatenate([np.asarray(r, dtype=float) for r in rings])
    ends = np.concatenate([np.roll(np.asarray(r, dtype=float), -1, axis=0) for r in rings])
    return starts, ends


def radial_integrals(rings: Sequence[np.ndarray], point) -> RadialIntegrals:
    """Exact ``∫ |p - q|``, ``∫ (p - q)/|p - q|`` and their q-derivative over oriented rings.

    Parameters
    ----------
    rings : sequence of (N, 2) arrays
        The region's boundary, shell counter-clockwise and holes clockwise (as
        :meth:`Part.rings_world` gives them). Zero-area bridges from clipping are harmless.
    point : (2,) array_like
        The point q.

    Notes
    -----
    With ``r = |p - q|``: ``∫ grad r dA = ∮ r n ds`` and ``div((p - q) r) = 3 r`` turn both area
    integrals into edge integrals of ``r``. On an edge at signed distance ``h`` from q, with
    arclength ``u`` measured from the foot of q, ``∫ r du = ½ [u r + h² asinh(u/|h|)]``.
    """
    q = np.asarray(point, dtype=float).reshape(2)
    rings = [np.asarray(r, dtype=float) for r in rings if len(r) >= 3]
    if not rings:
        return RadialIntegrals(0.0, np.zeros(2), np.zeros((2, 2)))
    p0, p1 = _edges(rings)
    d = p1 - p0
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 0.0
    p0, d, length = p0[keep] - q, d[keep], length[keep]
    t = d / length[:, None]
    n = np.stack([t[:, 1], -t[:, 0]], axis=-1)  # outward normal of a CCW shell edge
    h = np.einsum("ij,ij->i", p0, n)
    u0 = np.einsum("ij,ij->i", p0, t)
    u1 = u0 + length
    r0 = np.hypot(u0, h)
    r1 = np.hypot(u1, h)
    ah = np.abs(h)
    nonzero = ah > 1e-300
    safe = np.where(nonzero, ah, 1.0)
    log_term = np.where(nonzero, np.arcsinh(u1 / safe) - np.arcsinh(u0 / safe), 0.0)
    edge_r = 0.5 * (u1 * r1 - u0 * r0 + h * h * log_term)  # ∫ r ds along the edge
    direction = (n * edge_r[:, None]).sum(axis=0)
    distance = float((h * edge_r).sum() / 3.0)
    # ∫ (p - q)_i / r ds = h n_i ∫ du/r + t_i (r1 - r0)
    grad_edge = (h * log_term)[:, None] * n + (r1 - r0)[:, None] * t
    jacobian = -np.einsum("ei,ej->ij", grad_edge, n)
    return RadialIntegrals(distance, direction, jacobian)


def _rotational_order(polygon: Polygon, center, max_order: int) -> int:
    area = polygon.area
    for r in range(max_order, 1, -1):
        turned = affinity.rotate(polygon, 360.0 / r, origin=tuple(center))
        if polygon.symmetric_difference(turned).area <= 1e-7 * area:
            return r
    return 1


def rotational_symmetry(part: Part, max_order: int = 12) -> int:
    """Order r of the part's rotational symmetry about its centroid (1 for none, up to ``max_order``).

    >>> rotational_symmetry(Part([[0, 0], [2, 0], [2, 1], [0, 1]]))
    2
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    polygon = Polygon(part.vertices_local, list(part.holes_local))
    return _rotational_order(polygon, part.centroid, max_order)


def hull_symmetry(part: Part, max_order: int = 12) -> int:
    """Order of the rotational symmetry of the part's convex hull about the hull's centroid."""
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    hull = Polygon(part.vertices_local).convex_hull
    c = hull.centroid
    return _rotational_order(hull, (c.x, c.y), max_order)


def pivot_point(part: Part) -> np.ndarray:
    """The part's pivot in a constant-magnitude radial field, in its own frame.

    It is the point q minimizing ``∫ |p - q| dA`` (the area's geometric median): a part in
    :class:`~fieldassembly.physics.fields.UnitRadial` settles with its pivot on the center. Found by BFGS on the exact integral and
    its exact gradient ``-∫ (p - q)/|p - q| dA``; unique because the integral is strictly convex.
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    rings = part.rings_local
    res = optimize.minimize(lambda q: radial_integrals(rings, q).distance, part.centroid,
                            jac=lambda q: -radial_integrals(rings, q).direction, method="BFGS",
                            options={"gtol": 1e-12 * part.area})
    return np.asarray(res.x)
