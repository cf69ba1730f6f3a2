"""Regions a field is confined to: half planes, boxes, convex polygons and their intersections.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.clipping import clip_rings_halfplane, convex_halfplanes
from fieldassembly.geometry.moments import signed_area
from fieldassembly.validators import describe, number

__all__ = ["Region", "HalfPlane", "Box", "ConvexRegion", "Intersection"]


# ----------------------------------------------------------------------------------------------
# Regions
# ----------------------------------------------------------------------------------------------


class Region(ABC):
    """A convex region, the intersection of half-planes ``n · p <= offset``."""

    @abstractmethod
    def halfplanes(self) -> list[tuple[np.ndarray, float]]:
        """Unit normals and offsets of the bounding half-planes."""

    @cached_property
    def _matrix(self) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, float]]]:
        """The half-planes stacked: normals (m, 2), offsets (m,), and the list (computed once)."""
        planes = self.halfplanes()
        if not planes:
            return np.zeros((0, 2)), np.zeros(0), planes
        return np.array([n for n, _ in planes], dtype=float), np.array([o for _, o in planes], dtype=float), planes

    @cached_property
    def lines(self) -> tuple[tuple[float, float, float], ...]:
        """The bounding half-planes as floats ``(nx, ny, offset)``, in the order of :meth:`halfplanes`."""
        return tuple((float(n[0]), float(n[1]), float(o)) for n, o in self._matrix[2])

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """A box ``(xmin, ymin, xmax, ymax)`` holding the region (infinite sides where it is unbounded)."""
        normals, offsets, _ = self._matrix
        if not len(offsets):
            return (-math.inf, -math.inf, math.inf, math.inf)
        from scipy.optimize import linprog

        out = []
        for axis, sign in ((0, 1.0), (1, 1.0), (0, -1.0), (1, -1.0)):
            c = np.zeros(2)
            c[axis] = sign
            res = linprog(c, A_ub=normals, b_ub=offsets, bounds=[(None, None)] * 2, method="highs")
            if res.status == 0:
                out.append(float(res.x[axis]))
            elif res.status == 2:       # infeasible: an empty region
                return (math.inf, math.inf, -math.inf, -math.inf)
            else:
                out.append(-sign * math.inf)
        return (out[0], out[1], out[2], out[3])

    def misses_disk(self, center, radius: float) -> bool:
        """True when the disk certainly does not meet the region (a cheap test on :attr:`bounds`)."""
        xmin, ymin, xmax, ymax = self.bounds
        x, y = float(center[0]), float(center[1])
        return x + radius < xmin or x - radius > xmax or y + radius < ymin or y - radius > ymax

    def contains(self, points_world) -> np.ndarray:
        """Whether each point (…, 2) lies in the closed region."""
        pts = np.asarray(points_world, dtype=float)
        normals, offsets, _ = self._matrix
        if not len(offsets):
            return np.ones(pts.shape[:-1], dtype=bool)
        return np.all(pts @ normals.T <= offsets, axis=-1)

    def clip(self, rings_world: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Clip a region's oriented rings to this region."""
        out = list(rings_world)
        for normal, offset in self._matrix[2]:
            out = clip_rings_halfplane(out, normal, offset)
            if not out:
                break
        return out

    def classify(self, vertices_world: np.ndarray) -> str:
        """``"inside"``, ``"outside"`` or ``"straddling"`` for a polygon given by its shell.

        "outside" means some bounding line has every vertex on or beyond it (and one strictly beyond).
        """
        normals, offsets, _ = self._matrix
        if not len(offsets):
            return "inside"
        d = vertices_world @ normals.T - offsets
        beyond = d > 0.0
        if not beyond.any():
            return "inside"
        if np.any(np.all(d >= 0.0, axis=0) & beyond.any(axis=0)):
            return "outside"
        return "straddling"


def _halfplane(normal, offset, name: str) -> tuple[np.ndarray, float]:
    n = np.asarray(normal, dtype=float).reshape(2)
    norm = math.hypot(n[0], n[1])
    if not math.isfinite(norm) or norm == 0.0:
        raise InvalidFieldError(f"{name}.normal: expected a non-zero finite vector, got {normal!r}")
    return n / norm, number(offset, f"{name}.offset") / norm


@dataclass(frozen=True)
class HalfPlane(Region):
    """The half-plane ``normal · p <= offset`` (the normal need not be unit length)."""

    normal: tuple[float, float] = (1.0, 0.0)
    offset: float = 0.0

    def __post_init__(self) -> None:
        n, off = _halfplane(self.normal, self.offset, "HalfPlane")
        object.__setattr__(self, "normal", (float(n[0]), float(n[1])))
        object.__setattr__(self, "offset", off)

    def halfplanes(self) -> list[tuple[np.ndarray, float]]:
        return [(np.array(self.normal), self.offset)]


@dataclass(frozen=True)
class Box(Region):
    """The axis-aligned box ``xmin <= x <= xmax, ymin <= y <= ymax``; bounds may be infinite."""

    xmin: float = -math.inf
    xmax: float = math.inf
    ymin: float = -math.inf
    ymax: float = math.inf

    def __post_init__(self) -> None:
        for name in ("xmin", "xmax", "ymin", "ymax"):
            value = float(getattr(self, name))
            if math.isnan(value):
                raise InvalidFieldError(f"Box.{name}: expected a number, got nan")
            object.__setattr__(self, name, value)
        if not (self.xmin < self.xmax and self.ymin < self.ymax):
            raise InvalidFieldError(
                f"Box: expected xmin < xmax and ymin < ymax, got x [{self.xmin}, {self.xmax}], "
                f"y [{self.ymin}, {self.ymax}]"
            )

    def halfplanes(self) -> list[tuple[np.ndarray, float]]:
        out = []
        for normal, offset in (((1.0, 0.0), self.xmax), ((-1.0, 0.0), -self.xmin),
                               ((0.0, 1.0), self.ymax), ((0.0, -1.0), -self.ymin)):
            if math.isfinite(offset):
                out.append((np.array(normal), offset))
        return out


@dataclass(frozen=True, eq=False)
class ConvexRegion(Region):
    """A convex polygon region, given by its vertices in either orientation."""

    vertices: np.ndarray

    def __post_init__(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=float)
        except (TypeError, ValueError):
            v = np.empty((0,))  # not numbers: refused below with the others
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise InvalidFieldError(f"ConvexRegion.vertices: expected >= 3 finite [x, y] pairs, "
                                    f"got {describe(self.vertices)}")
        if signed_area(v) < 0:
            v = v[::-1].copy()
        poly = Polygon(v)
        if not poly.is_valid or abs(poly.convex_hull.area - poly.area) > 1e-12 * max(poly.area, 1.0):
            raise InvalidFieldError("ConvexRegion.vertices: polygon is not convex")
        if poly.area <= 0:
            raise InvalidFieldError("ConvexRegion.vertices: polygon has zero area")
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)

    def halfplanes(self) -> list[tuple[np.ndarray, float]]:
        # computed once per region (a batch's trials share their corridor's regions); a new list each call
        cached = self.__dict__.get("_halfplanes")
        if cached is None:
            cached = convex_halfplanes(self.vertices)
            for normal, _ in cached:
                normal.setflags(write=False)
            object.__setattr__(self, "_halfplanes", cached)
        return list(cached)


@dataclass(frozen=True)
class Intersection(Region):
    """The intersection of several convex regions."""

    regions: tuple[Region, ...]

    def halfplanes(self) -> list[tuple[np.ndarray, float]]:
        return [hp for r in self.regions for hp in r.halfplanes()]


def _intersect(a: Region | None, b: Region) -> Region:
    if a is None:
        return b
    parts = []
    for r in (a, b):
        parts.extend(r.regions if isinstance(r, Intersection) else (r,))
    return Intersection(tuple(parts))
