"""Exact polygon moments by Green's theorem: area, centroid, second moments of rings.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

__all__ = ["Moments", "ring_moments", "rings_moments", "signed_area"]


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
    x0 = ring[..., :, 0]
    y0 = ring[..., :, 1]
    x1 = np.roll(x0, -1, axis=-1)
    y1 = np.roll(y0, -1, axis=-1)
    cross = x0 * y1 - x1 * y0
    area = cross.sum(-1) / 2.0
    sx = ((x0 + x1) * cross).sum(-1) / 6.0
    sy = ((y0 + y1) * cross).sum(-1) / 6.0
    sxx = ((x0 * x0 + x0 * x1 + x1 * x1) * cross).sum(-1) / 12.0
    syy = ((y0 * y0 + y0 * y1 + y1 * y1) * cross).sum(-1) / 12.0
    sxy = ((x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross).sum(-1) / 24.0
    return np.stack([area, sx, sy, sxx, syy, sxy], axis=-1)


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
