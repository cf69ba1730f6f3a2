"""Parts, poses, exact mass properties and polygon clipping.

Frames, units and the polygon convention are in ``docs/conventions.md``.

Mass properties come from Green's theorem on each ring, so they are exact for any simple polygon,
convex or not, with or without holes. Clipping by a half-plane uses Sutherland–Hodgman on each
ring. For a non-convex ring the clipped ring may contain zero-area "bridges" along the clip line
where the true intersection has several pieces; their boundary integrals cancel in pairs, so the
moments of the clipped ring are still exact. :func:`clip_rings_convex` repeats the half-plane clip
for every edge of a convex cell.

Angles: :func:`wrap_angle` is the one wrap of the package, into ``(-pi, pi]``: the shortest signed
turn. Polygon operations beyond moments and clipping (decomposition, Minkowski sums, sweeps,
symmetry, distance integrals) are in :mod:`fieldassembly.polygons`.
"""

from __future__ import annotations

import math
from functools import cached_property
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.validators import number, positive

__all__ = [
    "Pose",
    "Moments",
    "Part",
    "to_world",
    "to_local",
    "rotation_matrix",
    "ring_moments",
    "rings_moments",
    "clip_ring_halfplane",
    "clip_rings_halfplane",
    "clip_rings_convex",
    "convex_halfplanes",
    "signed_area",
    "wrap_angle",
    "wrap_angles",
    "angle_in_period",
]


def wrap_angle(angle: float) -> float:
    """The equivalent angle in ``(-pi, pi]``: the shortest signed turn (a half turn is +pi).

    >>> wrap_angle(3 * math.pi / 2)
    -1.5707963267948966
    """
    wrapped = math.remainder(float(angle), 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def angle_in_period(theta: float, period: float = 2 * math.pi) -> float:
    """The representative of an orientation modulo ``period`` (a part's symmetry), in ``[0, period)``.

    This is not a turn (use :func:`wrap_angle` for that): it names the class of orientations that a
    part with that symmetry cannot tell apart.

    >>> angle_in_period(-0.5, math.pi)
    2.641592653589793
    """
    out = math.fmod(theta, period)
    if out < 0.0:
        out += period
    return 0.0 if out >= period else out


def wrap_angles(angles) -> np.ndarray:
    """:func:`wrap_angle` of every element of an array (the same rounding, element by element)."""
    return _WRAP(np.asarray(angles, dtype=float))[()]


_WRAP = np.vectorize(wrap_angle, otypes=[float])


def rotation_matrix(theta: float) -> np.ndarray:
    """The 2×2 counter-clockwise rotation by ``theta`` radians."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Pose:
    """Placement of a part's own frame in the world: ``(x, y, theta)``.

    ``x, y`` in length units, ``theta`` in radians, counter-clockwise positive.

    >>> Pose(1.0, 0.0, 0.0).to_world([[1.0, 2.0]]).tolist()
    [[2.0, 2.0]]
    """

    x: float
    y: float
    theta: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta"):
            object.__setattr__(self, name, number(getattr(self, name), f"pose.{name}", InvalidGeometryError))

    @classmethod
    def coerce(cls, pose: "Pose | Sequence[float]") -> "Pose":
        """Accept a :class:`Pose` or any ``(x, y, theta)`` sequence."""
        if isinstance(pose, Pose):
            return pose
        values = list(np.asarray(pose, dtype=float).ravel())
        if len(values) != 3:
            raise InvalidGeometryError(f"pose: expected (x, y, theta), got {len(values)} numbers")
        return cls(*values)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta])

    def to_world(self, points_local: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map points given in the part's frame to world coordinates."""
        pts = np.asarray(points_local, dtype=float)
        return pts @ rotation_matrix(self.theta).T + np.array([self.x, self.y])

    def to_local(self, points_world: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map world points into the part's frame."""
        pts = np.asarray(points_world, dtype=float)
        return (pts - np.array([self.x, self.y])) @ rotation_matrix(self.theta)

    def compose(self, other: "Pose") -> "Pose":
        """The pose of a frame given by ``other`` in this pose's frame, expressed in the world."""
        origin = self.to_world(np.array([[other.x, other.y]]))[0]
        return Pose(origin[0], origin[1], self.theta + other.theta)

    def inverse(self) -> "Pose":
        """The world frame expressed in this frame."""
        origin = -np.array([self.x, self.y]) @ rotation_matrix(self.theta)
        return Pose(origin[0], origin[1], -self.theta)


def to_world(pose: Pose | Sequence[float], points_local: np.ndarray) -> np.ndarray:
    """Map ``points_local`` (…, 2) from a part's frame into the world frame."""
    return Pose.coerce(pose).to_world(points_local)


def to_local(pose: Pose | Sequence[float], points_world: np.ndarray) -> np.ndarray:
    """Map ``points_world`` (…, 2) into the frame placed by ``pose``."""
    return Pose.coerce(pose).to_local(points_world)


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
        c = np.asarray(centroid_world, dtype=float) - rotation_matrix(theta) @ self.centroid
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
        """Moments of the piece of the posed part inside ``region`` (a :mod:`fieldassembly.fields` region)."""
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
