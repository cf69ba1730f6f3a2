"""Half-plane and convex-cell clipping of rings (Sutherland–Hodgman), orientation kept.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from fieldassembly.geometry.moments import signed_area

__all__ = ["clip_ring_halfplane", "clip_points_halfplane", "clip_rings_halfplane", "clip_rings_convex",
           "convex_halfplanes"]


def clip_ring_halfplane(ring: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Keep the part of an open ring where ``normal · p <= offset`` (Sutherland–Hodgman).

    The output keeps the input's orientation. For a non-convex ring it may contain zero-area
    bridges along the clip line; these do not change any moment (see the module docstring).
    Returns an empty ``(0, 2)`` array when nothing is kept.
    """
    dist = ring @ normal - offset
    inside = dist <= 0.0
    if inside.all():
        return ring
    if not inside.any():
        return np.empty((0, 2))
    out = _sutherland_hodgman(ring.tolist(), dist.tolist())
    if len(out) < 3:
        return np.empty((0, 2))
    return np.asarray(out)


def clip_points_halfplane(points: list, nx: float, ny: float, offset: float, dist: list | None = None) -> list:
    """:func:`clip_ring_halfplane` on a ring given as a list of ``(x, y)`` floats (the resultant's fast path).

    Parameters
    ----------
    points : list of (float, float)
        An open ring.
    nx, ny, offset : float
        The half-plane ``nx x + ny y <= offset``.
    dist : list of float, optional
        ``nx x + ny y - offset`` at each point, when the caller has it already.

    Returns
    -------
    list of (float, float)
        The clipped ring in the input's orientation, or an empty list when fewer than 3 points remain.
    """
    if dist is None:
        dist = [nx * x + ny * y - offset for x, y in points]
    out = _sutherland_hodgman(points, dist)
    return out if len(out) >= 3 else []


def _sutherland_hodgman(points: list, dist: list) -> list:
    """One Sutherland–Hodgman pass over a ring given as ``(x, y)`` floats and their distances to the line.

    Edge i runs from point i to point i + 1; it gives its start when that is inside (``dist <= 0``),
    then the crossing ``p_i + (p_j - p_i) d_i / (d_i - d_j)`` when its ends are on different sides.
    The loop walks the edges from the last one (n - 1, 0) on and rotates that edge's crossing to the
    end, so the output is the textbook order, point for point.
    """
    out: list = []
    append = out.append
    p, dp = points[-1], dist[-1]
    for q, dq in zip(points, dist):
        if dp <= 0.0:
            if dq <= 0.0:
                append(q)
                p, dp = q, dq
                continue
            t = dp / (dp - dq)
            append((p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t))
        elif dq <= 0.0:
            t = dp / (dp - dq)
            append((p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t))
            append(q)
        p, dp = q, dq
    if (dist[-1] <= 0.0) != (dist[0] <= 0.0):
        out.append(out.pop(0))
    return out


def clip_rings_halfplane(rings: Sequence[np.ndarray], normal, offset: float) -> list[np.ndarray]:
    """Clip every ring of a region by the half-plane ``normal · p <= offset``."""
    normal = np.asarray(normal, dtype=float)
    clipped = (clip_ring_halfplane(r, normal, offset) for r in rings)
    return [r for r in clipped if len(r) >= 3]


def convex_halfplanes(vertices: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """The half-planes ``(normal, offset)`` whose intersection is a CCW convex polygon."""
    out = []
    n = len(vertices)
    for i in range(n):
        a, b = vertices[i], vertices[(i + 1) % n]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / math.hypot(edge[0], edge[1])
        out.append((normal, float(normal @ a)))
    return out


def clip_rings_convex(rings: Sequence[np.ndarray], cell_vertices: np.ndarray) -> list[np.ndarray]:
    """Clip a region's rings by a convex cell given as CCW vertices."""
    cell = np.asarray(cell_vertices, dtype=float)
    if signed_area(cell) < 0:
        cell = cell[::-1]
    out = list(rings)
    for normal, offset in convex_halfplanes(cell):
        out = clip_rings_halfplane(out, normal, offset)
        if not out:
            break
    return out
