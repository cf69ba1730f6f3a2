"""Half-plane and convex-cell clipping of rings (Sutherland–Hodgman), orientation kept.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from fieldassembly.geometry.moments import signed_area

__all__ = ["clip_ring_halfplane", "clip_rings_halfplane", "clip_rings_convex", "convex_halfplanes"]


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
    out: list[np.ndarray] = []
    n = len(ring)
    for i in range(n):
        j = (i + 1) % n
        pi, pj = ring[i], ring[j]
        di, dj = dist[i], dist[j]
        if inside[i]:
            out.append(pi)
            if not inside[j]:
                out.append(pi + (pj - pi) * (di / (di - dj)))
        elif inside[j]:
            out.append(pi + (pj - pi) * (di / (di - dj)))
    if len(out) < 3:
        return np.empty((0, 2))
    return np.asarray(out)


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
