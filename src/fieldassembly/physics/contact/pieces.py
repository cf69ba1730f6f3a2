"""Convex pieces of a part for the contact engine: boundary edges never split.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.geometry.moments import signed_area
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import convex_decomposition

__all__ = ["convex_pieces", "thinnest_piece"]


# ----------------------------------------------------------------------------------------------
# Bodies from parts
# ----------------------------------------------------------------------------------------------


@lru_cache(maxsize=256)
def _pieces_cached(part: Part) -> tuple[np.ndarray, ...]:
    polygon = Polygon(part.vertices_local, [h for h in part.holes_local])
    pieces = []
    for ring in convex_decomposition(polygon):
        ring = np.asarray(ring, dtype=float)
        if signed_area(ring) < 0:
            ring = ring[::-1].copy()
        ring.setflags(write=False)
        pieces.append(ring)
    total = sum(signed_area(p) for p in pieces)
    if abs(total - part.area) > 1e-9 * part.area:
        raise InvalidGeometryError(
            f"part '{part.name}': its convex pieces cover area {total:.12g}, expected {part.area:.12g}")
    return tuple(pieces)


def convex_pieces(part: Part) -> list[np.ndarray]:
    """Convex pieces of a part, in the part's own frame, for the contact solver.

    Hertel–Mehlhorn on a constrained Delaunay triangulation
    (:func:`fieldassembly.geometry.convex_decomposition`): only the part's own vertices are used, so
    every boundary edge of the part (shell and holes) lies whole on one edge of exactly one piece. A
    sliding face is never split into several shapes, which would make a sliding part catch on the seam
    (docs/contact.md, "pymunk pitfalls").

    Parameters
    ----------
    part : Part

    Returns
    -------
    list of (N, 2) arrays
        Counter-clockwise, open, convex rings (read-only) whose union is the part and whose interiors
        are disjoint. A convex part comes back as one piece.

    Examples
    --------
    >>> len(convex_pieces(Part([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]])))
    4
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"convex_pieces: expected a Part, got {type(part).__name__}")
    return list(_pieces_cached(part))


@lru_cache(maxsize=256)
def thinnest_piece(part: Part) -> float:
    """The smallest width of any of the part's convex pieces (:func:`_min_width`), once per part."""
    return min(_min_width(piece) for piece in _pieces_cached(part))


def _min_width(ring: np.ndarray) -> float:
    """Smallest width of a convex polygon: over its edges, the largest distance of a vertex from the edge's line."""
    best = math.inf
    n = len(ring)
    for i in range(n):
        a, b = ring[i], ring[(i + 1) % n]
        e = b - a
        length = math.hypot(e[0], e[1])
        if length == 0.0:
            continue
        d = np.abs((ring[:, 0] - a[0]) * e[1] - (ring[:, 1] - a[1]) * e[0]) / length
        best = min(best, float(d.max()))
    return best
