"""The part: a laminar polygon with holes, its density, and its exact mass properties in any pose.

Conventions: ``docs/conventions.md``; the package's overview of moments and clipping:
:mod:`fieldassembly.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.geometry.moments import Moments, rings_moments, signed_area
from fieldassembly.geometry.pose import Pose, rotation_matrix
from fieldassembly.validators import number, pair, positive

__all__ = ["Part"]


def _as_ring(points, where: str) -> np.ndarray:
    try:
        ring = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidGeometryError(f"{where}: expected a list of [x, y] pairs, got {points!r}") from None
    if ring.ndim != 2 or ring.shape[1] != 2:
        raise InvalidGeometryError(
            f"{where}: expected a list of [x, y] pairs, got an array of shape {ring.shape}"
        )
    if len(ring) >= 2 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    if len(ring) < 3:
        raise InvalidGeometryError(f"{where}: expected at least 3 vertices, got {len(ring)}")
    bad = np.argwhere(~np.isfinite(ring))
    if bad.size:
        i = int(bad[0, 0])
        raise InvalidGeometryError(
            f"{where}: vertex {i} has a non-finite coordinate {ring[i].tolist()}"
        )
    return ring


def _ccw(ring: np.ndarray) -> np.ndarray:
    return ring if signed_area(ring) > 0 else ring[::-1].copy()


@dataclass(frozen=True, eq=False)
class Part:
    """A laminar part: a simple polygon (convex or not), optional holes, and a density.

    Parameters
    ----------
    vertices : (N, 2) array_like
        Shell in the part's own frame, either orientation, open or closed. N >= 3.
    density : float
        Mass per unit area rho, > 0.
    holes : sequence of (M, 2) array_like, optional
        Holes, each strictly inside the shell.
    name : str, optional
        Used in error messages and reports.

    Attributes
    ----------
    vertices_local : (N, 2) array
        The shell, counter-clockwise, open.
    holes_local : tuple of (M, 2) arrays
        The holes, each counter-clockwise, open.
    area, mass, inertia : float
        S, M = rho S and I_z = rho (Jxx + Jyy) about the centroid.
    centroid : (2,) array
        Centroid in the part's own frame.
    second_moments : (2, 2) array
        J about the centroid in the part's own frame.

    Raises
    ------
    InvalidGeometryError
        For fewer than 3 vertices, non-finite coordinates, a self-intersection (with its
        location), zero area, a hole outside the shell, or density <= 0.

    Examples
    --------
    >>> Part([[0, 0], [2, 0], [2, 1], [0, 1]]).centroid.tolist()
    [1.0, 0.5]
    """

    vertices: np.ndarray
    density: float = 1.0
    holes: tuple = ()
    name: str = "part"
    vertices_local: np.ndarray = field(init=False, repr=False)
    holes_local: tuple = field(init=False, repr=False)
    area: float = field(init=False)
    centroid: np.ndarray = field(init=False, repr=False)
    second_moments: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = f"part '{self.name}'"
        density = positive(self.density, f"{where}: density", InvalidGeometryError)
        shell = _ccw(_as_ring(self.vertices, f"{where} vertices"))
        holes = tuple(
            _ccw(_as_ring(h, f"{where} hole {i}")) for i, h in enumerate(self.holes or ())
        )
        polygon = Polygon(shell, [h for h in holes])
        centred = shell - shell.mean(axis=0)
        extent = float(np.abs(centred).max())
        if extent == 0.0 or np.linalg.matrix_rank(centred, tol=1e-12 * extent) < 2:
            raise InvalidGeometryError(f"{where}: polygon has zero area (all vertices on one line)")
        reason = shapely.is_valid_reason(polygon)
        if reason != "Valid Geometry":
            raise InvalidGeometryError(f"{where}: {_describe_invalidity(reason)}")
        if polygon.area <= 0.0:
            raise InvalidGeometryError(f"{where}: polygon has zero area")
        for arr in (shell, *holes):
            arr.setflags(write=False)
        moments = rings_moments(self.rings_local_from(shell, holes), origin=shell.mean(axis=0))
        polar = density * float(moments.second_moments[0, 0] + moments.second_moments[1, 1])
        if not (moments.area > 0 and math.isfinite(density * moments.area) and density * moments.area > 0
                and math.isfinite(polar) and polar > 0):
            raise InvalidGeometryError(f"{where}: its mass or moment of inertia is not a positive finite number "
                                       f"(area {moments.area:.3g}, density {density:.3g}); rescale the units")
        centroid = moments.centroid
        centroid.setflags(write=False)
        jmat = moments.second_moments
        jmat.setflags(write=False)
        object.__setattr__(self, "density", density)
        object.__setattr__(self, "vertices", shell)
        object.__setattr__(self, "holes", holes)
        object.__setattr__(self, "vertices_local", shell)
        object.__setattr__(self, "holes_local", holes)
        object.__setattr__(self, "area", moments.area)
        object.__setattr__(self, "centroid", centroid)
        object.__setattr__(self, "second_moments", jmat)

    @staticmethod
    def rings_local_from(shell: np.ndarray, holes: Sequence[np.ndarray]) -> list[np.ndarray]:
        return [shell, *[h[::-1] for h in holes]]

    @property
    def rings_local(self) -> list[np.ndarray]:
        """Oriented rings for integration: shell CCW, holes CW, in the part's frame."""
        return self.rings_local_from(self.vertices_local, self.holes_local)

    @property
    def mass(self) -> float:
        """M = rho S."""
        return self.density * self.area

    @property
    def inertia(self) -> float:
        """Polar moment about the centroid, I_z = rho (Jxx + Jyy)."""
        return self.density * float(self.second_moments[0, 0] + self.second_moments[1, 1])

    @cached_property
    def radius(self) -> float:
        """Largest distance from the centroid to a shell vertex."""
        return float(np.max(np.hypot(*(self.vertices_local - self.centroid).T)))

    def rings_world(self, pose: Pose | Sequence[float]) -> list[np.ndarray]:
        """Oriented rings (shell CCW, holes CW) placed in the world by ``pose``."""
        pose = Pose.coerce(pose)
        return [pose.to_world(r) for r in self.rings_local]

    def polygon_world(self, pose: Pose | Sequence[float]) -> Polygon:
        """The part as a shapely polygon placed in the world by ``pose``."""
        pose = Pose.coerce(pose)
        return Polygon(pose.to_world(self.vertices_local), [pose.to_world(h) for h in self.holes_local])

    def centroid_world(self, pose: Pose | Sequence[float]) -> np.ndarray:
        return Pose.coerce(pose).to_world(self.centroid[None, :])[0]

    def pose_from_centroid(self, centroid_world, theta: float) -> Pose:
        """The frame pose that puts the centroid at ``centroid_world`` with angle ``theta``."""
        theta = number(theta, "theta", InvalidGeometryError)
        c = pair(centroid_world, "centroid_world", InvalidGeometryError) - rotation_matrix(theta) @ self.centroid
        return Pose(c[0], c[1], theta)

    def second_moments_world(self, theta: float) -> np.ndarray:
        """J about the centroid in world axes for a part turned by ``theta``: R J Rᵀ."""
        rot = rotation_matrix(theta)
        return rot @ self.second_moments @ rot.T

    def moments_world(self, pose: Pose | Sequence[float]) -> Moments:
        """Moments of the whole part in world coordinates."""
        pose = Pose.coerce(pose)
        return Moments(self.area, self.centroid_world(pose), self.second_moments_world(pose.theta))

    def clipped_moments(self, pose: Pose | Sequence[float], region) -> Moments:
        """Moments of the piece of the posed part inside ``region`` (a :mod:`fieldassembly.physics.fields` region)."""
        pose = Pose.coerce(pose)
        rings = region.clip(self.rings_world(pose))
        return rings_moments(rings, origin=self.centroid_world(pose))

    def with_density(self, density: float) -> "Part":
        return Part(self.vertices_local, density=density, holes=self.holes_local, name=self.name)


def _describe_invalidity(reason: str) -> str:
    """Turn a GEOS validity reason such as ``Self-intersection[0.5 0.5]`` into a sentence."""
    text, _, loc = reason.partition("[")
    loc = loc.rstrip("]").split()
    where = f" at ({', '.join(f'{float(v):.6g}' for v in loc)})" if loc else ""
    text = text.strip()
    lower = text.lower()
    if "self-intersection" in lower or "ring self-intersection" in lower:
        return f"polygon self-intersects{where}"
    if "hole lies outside shell" in lower:
        return f"a hole lies outside the shell{where}"
    if "nested holes" in lower or "interior is disconnected" in lower or "holes are nested" in lower:
        return f"holes overlap or disconnect the part{where}"
    if "too few points" in lower:
        return f"expected at least 3 distinct vertices{where}"
    return f"invalid polygon ({text}){where}"
