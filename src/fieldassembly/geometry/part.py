"""The part: a laminar polygon with holes, its density, and its exact mass properties in any pose.

Conventions: ``docs/conventions.md``; the package's overview of moments and clipping:
:mod:`fieldassembly.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.geometry.clipping import clip_points_halfplane
from fieldassembly.geometry.moments import Moments, central_moments, rings_moments, signed_area
from fieldassembly.geometry.pose import Pose, rotation_matrix
from fieldassembly.validators import number, pair, positive

__all__ = ["Part", "PartAtPose"]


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

    @cached_property
    def _floats(self) -> "_PartFloats":
        """The part's constants as floats, for :class:`PartAtPose` (computed once per part)."""
        j = self.second_moments
        rings = tuple([(float(x), float(y)) for x, y in r.tolist()] for r in self.rings_local)
        extent = float(np.abs(self.vertices_local).sum(axis=1).max())
        return _PartFloats(float(self.centroid[0]), float(self.centroid[1]), float(j[0, 0]), float(j[1, 1]),
                           float(j[0, 1]), float(self.area), self.radius, extent, rings)


class _PartFloats(NamedTuple):
    centroid_x: float
    centroid_y: float
    jxx: float
    jyy: float
    jxy: float
    area: float
    radius: float
    extent: float         # the largest |x| + |y| of a shell vertex, part frame
    rings: tuple          # oriented rings (shell CCW, holes CW), each a list of (x, y) floats, part frame


class PartAtPose:
    """A part placed at a pose, with what the field resultant needs, each piece computed once, in floats.

    One is made per resultant evaluation and shared by every field of a sum, so that the world
    centroid, the rotated second moments ``R J Rᵀ``, the world rings, the signed distances of the
    vertices to a line and the moments of a clipped piece are computed at most once per call. It is
    a scratch object for one evaluation, not a value: its caches grow as it is asked.

    Parameters
    ----------
    part : Part
    x, y, theta : float
        The pose of the part's frame (length units, radians); finite (not checked here).
    pose : Pose, optional
        The same pose as a :class:`Pose`, when the caller has one; built on first use otherwise.

    Attributes
    ----------
    centroid_x, centroid_y : float
        The part's centroid in the world frame.
    area, radius : float
        The part's area S and the largest distance from its centroid to a shell vertex.
    scale : float
        A bound on ``|x| + |y|`` of the world vertices: what their rounding errors are relative to.

    Notes
    -----
    Half-planes are named by the caller's keys (any hashable, one per distinct line within the life of
    the object) so that distances and clipped moments can be shared between fields.
    """

    __slots__ = ("part", "x", "y", "theta", "cos", "sin", "centroid_x", "centroid_y", "area", "radius", "scale",
                 "_pose", "_floats", "_second", "_rings", "_distances", "_clipped", "_moments")

    def __init__(self, part: Part, x: float, y: float, theta: float, pose: Pose | None = None):
        data = part._floats
        self.part = part
        self.x, self.y, self.theta = x, y, theta
        self._pose = pose
        self.cos = c = math.cos(theta)
        self.sin = s = math.sin(theta)
        self.centroid_x = c * data.centroid_x - s * data.centroid_y + x
        self.centroid_y = s * data.centroid_x + c * data.centroid_y + y
        self.area = data.area
        self.radius = data.radius
        self.scale = abs(x) + abs(y) + data.extent
        self._floats = data
        self._second = None
        self._rings = None
        self._distances = {}
        self._clipped = {}
        self._moments = {}

    @property
    def pose(self) -> Pose:
        """The pose as a :class:`Pose` (for fields evaluated through their own ``wrench``)."""
        if self._pose is None:
            self._pose = Pose(self.x, self.y, self.theta)
        return self._pose

    def second_moments_world(self) -> tuple[float, float, float]:
        """``(Jxx, Jyy, Jxy)`` about the centroid in world axes: the entries of ``R J Rᵀ``."""
        if self._second is None:
            d, c, s = self._floats, self.cos, self.sin
            cc, ss, cs = c * c, s * s, c * s
            self._second = (cc * d.jxx - 2.0 * cs * d.jxy + ss * d.jyy,
                            ss * d.jxx + 2.0 * cs * d.jxy + cc * d.jyy,
                            cs * (d.jxx - d.jyy) + (cc - ss) * d.jxy)
        return self._second

    def rings_world(self) -> list:
        """The oriented rings (shell first) in the world frame, each a list of ``(x, y)`` floats."""
        if self._rings is None:
            c, s, x, y = self.cos, self.sin, self.x, self.y
            self._rings = [[(c * u - s * v + x, s * u + c * v + y) for u, v in ring] for ring in self._floats.rings]
        return self._rings

    def distances(self, key, nx: float, ny: float, offset: float) -> list:
        """``nx x + ny y - offset`` at every vertex, one list per ring (shell first); cached by ``key``."""
        out = self._distances.get(key)
        if out is None:
            out = [[nx * x + ny * y - offset for x, y in ring] for ring in self.rings_world()]
            self._distances[key] = out
        return out

    def clipped_moments(self, cuts: tuple, lines) -> tuple[float, ...]:
        """Moments of the piece of the part where ``nx x + ny y <= offset`` for every line in ``cuts``.

        Parameters
        ----------
        cuts : tuple of keys
            The lines, in the order they are applied; ``lines[key]`` is ``(nx, ny, offset)``.
        lines : mapping or sequence
            The lines by key.

        Returns
        -------
        tuple of 6 floats
            ``(S, cx, cy, Jxx, Jyy, Jxy)`` as :func:`~fieldassembly.geometry.moments.central_moments`,
            the centroid relative to the part's. Pieces clipped by a prefix of ``cuts`` are reused.
        """
        out = self._moments.get(cuts)
        if out is None:
            rings = self._clip(cuts, lines)
            out = central_moments(rings, self.centroid_x, self.centroid_y)
            self._moments[cuts] = out
        return out

    def _clip(self, cuts: tuple, lines) -> list:
        """The rings clipped by ``cuts`` in order, from the longest prefix already clipped."""
        done = len(cuts)
        while done and cuts[:done] not in self._clipped:
            done -= 1
        rings = self._clipped[cuts[:done]] if done else self.rings_world()
        for k in range(done, len(cuts)):
            if not rings:
                break
            nx, ny, offset = lines[cuts[k]]
            if k == 0:
                pairs = zip(rings, self.distances(cuts[k], nx, ny, offset))
            else:
                pairs = ((ring, [nx * x + ny * y - offset for x, y in ring]) for ring in rings)
            rings = [clipped for clipped in (clip_points_halfplane(ring, nx, ny, offset, d) for ring, d in pairs)
                     if clipped]
            self._clipped[cuts[:k + 1]] = rings
        return rings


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
