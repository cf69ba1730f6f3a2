"""Exact polygon moments by Green's theorem: area, centroid, second moments of rings.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

__all__ = ["Moments", "ring_moments", "rings_moments", "points_moments", "central_moments", "signed_area"]


def signed_area(ring: np.ndarray) -> float:
    """Shoelace area of an open ring: positive when counter-clockwise."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def ring_moments(ring: np.ndarray) -> np.ndarray:
    """Signed area moments of one open ring by Green's theorem.

    Parameters
    ----------
    ring : (..., N, 2) array
        Open ring(s); a leading batch shape is allowed. Counter-clockwise rings give positive
        moments, clockwise rings negative ones.

    Returns
    -------
    (..., 6) array
        ``[A, ∫x, ∫y, ∫x², ∫y², ∫xy]`` about the coordinate origin.
    """
    # each edge (p_i, p_i+1) of the ring closed once: the same sums as with np.roll, in fewer operations
    closed = np.concatenate((ring, ring[..., :1, :]), axis=-2)
    x0 = closed[..., :-1, 0]
    y0 = closed[..., :-1, 1]
    x1 = closed[..., 1:, 0]
    y1 = closed[..., 1:, 1]
    cross = x0 * y1 - x1 * y0
    terms = np.stack([
        cross,
        (x0 + x1) * cross,
        (y0 + y1) * cross,
        (x0 * x0 + x0 * x1 + x1 * x1) * cross,
        (y0 * y0 + y0 * y1 + y1 * y1) * cross,
        (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross,
    ], axis=-2)
    # summed along the contiguous last axis: numpy's pairwise sum, as in the one-sum-per-moment form
    return terms.sum(-1) / _GREEN_DENOMINATORS


_GREEN_DENOMINATORS = np.array([2.0, 6.0, 6.0, 12.0, 12.0, 24.0])


@dataclass(frozen=True)
class Moments:
    """Area, centroid and second moments of a planar region.

    Attributes
    ----------
    area : float
        Signed area S (positive for a properly oriented region).
    centroid : (2,) array
        Centroid in the frame the region was given in.
    second_moments : (2, 2) array
        ``J = [[∫X², ∫XY], [∫XY, ∫Y²]]`` about the centroid, ``X, Y`` measured from it.
    """

    area: float
    centroid: np.ndarray
    second_moments: np.ndarray

    @classmethod
    def from_raw(cls, raw: np.ndarray, origin: np.ndarray | None = None) -> "Moments":
        """Build from ``[A, ∫x, ∫y, ∫x², ∫y², ∫xy]`` measured about ``origin``."""
        area, sx, sy, sxx, syy, sxy = (float(v) for v in raw)
        origin = np.zeros(2) if origin is None else np.asarray(origin, dtype=float)
        if area == 0.0:
            return cls(0.0, origin.copy(), np.zeros((2, 2)))
        cx, cy = sx / area, sy / area
        jxx = sxx - area * cx * cx
        jyy = syy - area * cy * cy
        jxy = sxy - area * cx * cy
        return cls(area, origin + np.array([cx, cy]), np.array([[jxx, jxy], [jxy, jyy]]))


def rings_moments(rings: Iterable[np.ndarray], origin: np.ndarray | None = None) -> Moments:
    """Moments of the region bounded by oriented rings (shell CCW, holes CW).

    Coordinates are taken relative to ``origin`` (defaults to the first vertex) for accuracy far
    from the world origin.
    """
    rings = [np.asarray(r, dtype=float) for r in rings]
    rings = [r for r in rings if len(r) >= 3]
    if not rings:
        return Moments(0.0, np.zeros(2) if origin is None else np.asarray(origin, float), np.zeros((2, 2)))
    origin = rings[0][0].copy() if origin is None else np.asarray(origin, dtype=float)
    raw = sum(ring_moments(r - origin) for r in rings)
    return Moments.from_raw(raw, origin)


def points_moments(points: list, origin_x: float, origin_y: float) -> tuple[float, ...]:
    """:func:`ring_moments` of a ring given as a list of ``(x, y)`` floats, about ``(origin_x, origin_y)``.

    The same Green's-theorem sums, in floats (the resultant's fast path on small rings, where an array
    operation costs more than the arithmetic it does).
    """
    a = sx = sy = sxx = syy = sxy = 0.0
    x0, y0 = points[-1]
    x0 -= origin_x
    y0 -= origin_y
    for x1, y1 in points:
        x1 -= origin_x
        y1 -= origin_y
        cross = x0 * y1 - x1 * y0
        a += cross
        sx += (x0 + x1) * cross
        sy += (y0 + y1) * cross
        sxx += (x0 * x0 + x0 * x1 + x1 * x1) * cross
        syy += (y0 * y0 + y0 * y1 + y1 * y1) * cross
        sxy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross
        x0, y0 = x1, y1
    return (a / 2.0, sx / 6.0, sy / 6.0, sxx / 12.0, syy / 12.0, sxy / 24.0)


def central_moments(rings: Sequence[list], origin_x: float, origin_y: float) -> tuple[float, ...]:
    """Area, centroid and second moments of the region bounded by oriented rings, as floats.

    Parameters
    ----------
    rings : sequence of lists of (float, float)
        Oriented rings (shell CCW, holes CW); rings of fewer than 3 points are skipped.
    origin_x, origin_y : float
        The point the coordinates are taken from (a part's centroid, for accuracy).

    Returns
    -------
    tuple of 6 floats
        ``(S, cx, cy, Jxx, Jyy, Jxy)``: the area, the centroid *relative to the origin*, and the
        second moments about the centroid (as :meth:`Moments.from_raw`); all zero for a zero area.
    """
    area = sx = sy = sxx = syy = sxy = 0.0
    for ring in rings:
        if len(ring) >= 3:
            ra, rx, ry, rxx, ryy, rxy = points_moments(ring, origin_x, origin_y)
            area += ra
            sx += rx
            sy += ry
            sxx += rxx
            syy += ryy
            sxy += rxy
    if area == 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cx, cy = sx / area, sy / area
    return (area, cx, cy, sxx - area * cx * cx, syy - area * cy * cy, sxy - area * cx * cy)
