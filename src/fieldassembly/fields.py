"""Programmable force fields: spatial laws, time profiles, regions, and exact resultants.

Frames, units and symbols are in ``docs/conventions.md``. A field is a force per unit area
``f(p, t) = g(t) · s(p)`` on the points ``p`` of a region; it acts on a part through its
*resultant*: the force ``F = ∫ f`` over the part (world frame) and the torque ``T = ∫ (p - c) × f``
about the part's centroid ``c``.

Every spatial law here except :class:`FunctionField` is affine, ``s(p) = A p + b``. On a region of
area ``S_R``, centroid ``c_R`` and second moments ``J_R`` about ``c_R`` its resultant is exact
(NOTES.md, "Resultants of affine fields")::

    F = S_R (A c_R + b)
    T = (c_R - c) × F + A_yx J_Rxx - A_xy J_Ryy + (A_yy - A_xx) J_Rxy

A field confined to a convex region acts on the clipped piece of the part, so a part straddling
the region's boundary gets the exact partial force and torque.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import Callable, Sequence

import numpy as np
import shapely
from scipy import integrate, special
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError
from fieldassembly.polygons import radial_integrals
from fieldassembly.validators import number, pair
from fieldassembly.geometry import (
    Moments,
    Part,
    Pose,
    clip_rings_halfplane,
    convex_halfplanes,
    signed_area,
)

__all__ = [
    "Wrench",
    "Profile",
    "Constant",
    "FadeOut",
    "UserProfile",
    "Region",
    "HalfPlane",
    "Box",
    "ConvexRegion",
    "Intersection",
    "Field",
    "AffineField",
    "Radial",
    "Curl",
    "Push",
    "Elliptic",
    "RadialGravity",
    "Affine",
    "FunctionField",
    "FieldSum",
    "squeeze",
    "UnitRadial",
    "affine_wrench",
]


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Wrench:
    """A planar resultant: ``force_world`` (Fx, Fy) and ``torque`` about the part's centroid."""

    force_world: np.ndarray
    torque: float

    @classmethod
    def zero(cls) -> "Wrench":
        return cls(np.zeros(2), 0.0)

    def __add__(self, other: "Wrench") -> "Wrench":
        return Wrench(self.force_world + other.force_world, self.torque + other.torque)

    def scaled(self, factor: float) -> "Wrench":
        return Wrench(self.force_world * factor, self.torque * factor)

    def as_array(self) -> np.ndarray:
        return np.array([self.force_world[0], self.force_world[1], self.torque])


# ----------------------------------------------------------------------------------------------
# Time profiles
# ----------------------------------------------------------------------------------------------


class Profile(ABC):
    """A scalar time profile g(t) multiplying a spatial field.

    Attributes
    ----------
    breakpoints : tuple of float
        Times where g or its derivative jumps; the integrator restarts there.
    support : (float, float)
        Interval outside which g is zero (the end may be ``inf``).
    """

    breakpoints: tuple[float, ...] = ()
    support: tuple[float, float] = (-math.inf, math.inf)

    @abstractmethod
    def __call__(self, t):
        """g at time ``t`` (scalar or array)."""

    @property
    def integral(self) -> float:
        """G = ∫ g dt over the support (``inf`` when it does not converge)."""
        lo, hi = self.support
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return math.inf
        points = [p for p in self.breakpoints if lo < p < hi]
        value, _ = integrate.quad(lambda t: float(self(t)), lo, hi, points=points or None,
                                  epsabs=1e-13, epsrel=1e-12, limit=200)
        return value

    def end(self) -> float:
        """The time after which g is zero."""
        return self.support[1]


@dataclass(frozen=True)
class Constant(Profile):
    """g(t) = ``value`` from ``start`` on, 0 before it (a static field, switched on at ``start``).

    Parameters
    ----------
    value : float
        The constant factor.
    start : float
        Switch-on time (default ``-inf``: always on). A finite start is a breakpoint.
    """

    value: float = 1.0
    start: float = -math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", number(self.value, "Constant.value"))
        start = float(self.start) if isinstance(self.start, (int, float)) and not isinstance(self.start, bool) \
            else math.nan
        if math.isnan(start) or start == math.inf:
            raise InvalidFieldError(f"Constant.start: expected a finite time or -inf, got {self.start!r}")
        object.__setattr__(self, "start", start)

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return (self.start,) if math.isfinite(self.start) else ()

    @property
    def support(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.start, math.inf)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.start, self.value, 0.0)[()]

    @property
    def integral(self) -> float:
        return math.inf if self.value != 0.0 else 0.0


@dataclass(frozen=True)
class FadeOut(Profile):
    """The paper's dynamic profile, time-scaled: g(t) = 1 - sin((t - t0)/tau) on [t0, t0 + tau pi/2].

    It is zero before ``t0`` and after ``t0 + tau pi/2``. With ``t0 = 0, tau = 1`` this is the profile
    of eqs. (11) and (16); its integral is G = tau (pi/2 - 1) (NOTES.md, rotation and push laws).

    Parameters
    ----------
    t0 : float
        Start time, in time units.
    tau : float
        Time scale, > 0.
    """

    t0: float = 0.0
    tau: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0", number(self.t0, "FadeOut.t0"))
        tau = number(self.tau, "FadeOut.tau")
        if tau <= 0:
            raise InvalidFieldError(f"FadeOut.tau: expected > 0, got {self.tau!r}")
        object.__setattr__(self, "tau", tau)

    @property
    def duration(self) -> float:
        """Length of the active phase, tau pi/2."""
        return self.tau * math.pi / 2.0

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return (self.t0, self.t0 + self.duration)

    @property
    def support(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.t0, self.t0 + self.duration)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        s = (t - self.t0) / self.tau
        active = (s >= 0.0) & (s <= math.pi / 2.0)
        return np.where(active, 1.0 - np.sin(np.clip(s, 0.0, math.pi / 2.0)), 0.0)[()]

    @property
    def integral(self) -> float:
        return self.tau * (math.pi / 2.0 - 1.0)


@dataclass(frozen=True)
class UserProfile(Profile):
    """A profile given by a user function ``func(t) -> float``.

    Parameters
    ----------
    func : callable
        g(t); must accept a float. Values outside ``support`` are taken as zero.
    support : (float, float)
        Where g may be non-zero. A finite support gives a finite integral G.
    breakpoints : sequence of float
        Times where g or its derivative jumps, so the integrator restarts there.
    """

    func: Callable[[float], float]
    support: tuple[float, float] = (0.0, math.inf)
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not callable(self.func):
            raise InvalidFieldError(f"UserProfile.func: expected a callable, got {self.func!r}")
        lo, hi = (float(v) for v in self.support)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise InvalidFieldError(f"UserProfile.support: expected lo < hi, got {self.support!r}")
        object.__setattr__(self, "support", (lo, hi))
        pts = tuple(sorted({float(p) for p in (*self.breakpoints, lo, hi) if math.isfinite(p)}))
        object.__setattr__(self, "breakpoints", pts)

    def __call__(self, t):
        t_arr = np.asarray(t, dtype=float)
        lo, hi = self.support
        values = np.vectorize(lambda s: float(self.func(s)) if lo <= s <= hi else 0.0, otypes=[float])(t_arr)
        return values[()]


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
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise InvalidFieldError(f"ConvexRegion.vertices: expected >= 3 finite [x, y] pairs, got {self.vertices!r}")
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
        return convex_halfplanes(self.vertices)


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


# ----------------------------------------------------------------------------------------------
# Fields
# ----------------------------------------------------------------------------------------------


class Field(ABC):
    """A force per unit area acting on parts. Subclasses give the spatial law and its resultant."""

    @abstractmethod
    def wrench(self, part: Part, pose: Pose | Sequence[float], time: float) -> Wrench:
        """Resultant force (world frame) and torque about the centroid on ``part`` at ``pose``."""

    @abstractmethod
    def force_density(self, points_world, time: float) -> np.ndarray:
        """The force per unit area at world points (…, 2), zero outside the field's region."""

    @abstractmethod
    def within(self, region: Region) -> "Field":
        """The same field confined to ``region`` (intersected with any region it already has)."""

    @abstractmethod
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the field's time profile has a kink or jump."""

    @abstractmethod
    def boundaries(self) -> list[tuple[np.ndarray, float]]:
        """Region boundary lines ``(normal, offset)``; crossing one restarts the integrator."""

    def __add__(self, other: "Field") -> "FieldSum":
        if not isinstance(other, Field):
            return NotImplemented
        left = self.fields if isinstance(self, FieldSum) else (self,)
        right = other.fields if isinstance(other, FieldSum) else (other,)
        return FieldSum(tuple(left) + tuple(right))

    def __radd__(self, other):
        if other == 0:
            return self
        return NotImplemented


def affine_wrench(matrix: np.ndarray, offset: np.ndarray, region: Moments, centroid: np.ndarray) -> Wrench:
    """Exact resultant of ``f(p) = A p + b`` over a region with the given moments.

    Parameters
    ----------
    matrix, offset : (2, 2), (2,) arrays
        A and b of the affine law, world frame.
    region : Moments
        Area S_R, centroid c_R and second moments J_R (about c_R) of the acted-on region.
    centroid : (2,) array
        The part's centroid c, about which the torque is taken.

    Notes
    -----
    NOTES.md, "Resultants of affine fields": ``F = S_R (A c_R + b)`` and
    ``T = (c_R - c) × F + A_yx J_Rxx - A_xy J_Ryy + (A_yy - A_xx) J_Rxy``.
    """
    if region.area == 0.0:
        return Wrench.zero()
    a = matrix
    force = region.area * (a @ region.centroid + offset)
    j = region.second_moments
    torque = (
        _cross(region.centroid - centroid, force)
        + a[1, 0] * j[0, 0]
        - a[0, 1] * j[1, 1]
        + (a[1, 1] - a[0, 0]) * j[0, 1]
    )
    return Wrench(force, float(torque))


class _Confinable:
    """Shared region/profile plumbing for fields defined by a spatial law and a profile."""

    region: Region | None
    profile: Profile

    def within(self, region: Region):
        if not isinstance(region, Region):
            raise InvalidFieldError(f"within: expected a Region, got {region!r}")
        return replace(self, region=_intersect(self.region, region))

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.profile.breakpoints)

    def boundaries(self) -> list[tuple[np.ndarray, float]]:
        return [] if self.region is None else self.region.halfplanes()

    def _mask(self, points: np.ndarray) -> np.ndarray:
        if self.region is None:
            return np.ones(points.shape[:-1], dtype=bool)
        return self.region.contains(points)


class AffineField(_Confinable, Field):
    """A field ``g(t) (A p + b)``, optionally confined to a region; subclasses set A and b."""

    @abstractmethod
    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """The world-frame ``(A, b)`` of the spatial law."""

    def region_moments(self, part: Part, pose: Pose) -> Moments:
        """Moments of the piece of the posed part that the field acts on."""
        if self.region is None:
            return part.moments_world(pose)
        centroid = part.centroid_world(pose)
        if self.region.misses_disk(centroid, part.radius):
            return Moments(0.0, centroid, np.zeros((2, 2)))
        shell_world = pose.to_world(part.vertices_local)
        where = self.region.classify(shell_world)
        if where == "inside":
            return part.moments_world(pose)
        if where == "outside":
            return Moments(0.0, part.centroid_world(pose), np.zeros((2, 2)))
        return part.clipped_moments(pose, self.region)

    def wrench(self, part: Part, pose, time: float) -> Wrench:
        gain = float(self.profile(time))
        if gain == 0.0:
            return Wrench.zero()
        pose = Pose.coerce(pose)
        a, b = self.affine()
        return affine_wrench(a, b, self.region_moments(part, pose), part.centroid_world(pose)).scaled(gain)

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = np.asarray(points_world, dtype=float)
        a, b = self.affine()
        values = (pts @ a.T + b) * float(self.profile(time))
        return np.where(self._mask(pts)[..., None], values, 0.0)


def _profile(profile) -> Profile:
    if not isinstance(profile, Profile):
        raise InvalidFieldError(f"profile: expected a Profile (Constant, FadeOut, UserProfile), got {profile!r}")
    return profile


def _region(region) -> Region | None:
    if region is not None and not isinstance(region, Region):
        raise InvalidFieldError(f"region: expected a Region or None, got {region!r}")
    return region


_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class Radial(AffineField):
    """Radial field ``-beta (p - center)``, eq. (6), with stiffness ``beta`` > 0."""

    beta: float = 1.0
    center: tuple[float, float] = (0.0, 0.0)
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", number(self.beta, "Radial.beta"))
        object.__setattr__(self, "center", tuple(pair(self.center, "Radial.center")))
        _profile(self.profile), _region(self.region)

    def affine(self):
        a = -self.beta * np.eye(2)
        return a, -a @ np.asarray(self.center)


@dataclass(frozen=True)
class Curl(AffineField):
    """Curl field ``beta rot90(p - center)``, eq. (11) with the profile as its time factor."""

    beta: float = 1.0
    center: tuple[float, float] = (0.0, 0.0)
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", number(self.beta, "Curl.beta"))
        object.__setattr__(self, "center", tuple(pair(self.center, "Curl.center")))
        _profile(self.profile), _region(self.region)

    def affine(self):
        a = self.beta * _ROT90
        return a, -a @ np.asarray(self.center)


@dataclass(frozen=True)
class Push(AffineField):
    """Uniform push ``gamma n(angle)`` with ``n = (cos angle, sin angle)``, eq. (16)."""

    gamma: float = 1.0
    angle: float = 0.0
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", number(self.gamma, "Push.gamma"))
        object.__setattr__(self, "angle", number(self.angle, "Push.angle"))
        _profile(self.profile), _region(self.region)

    def affine(self):
        return np.zeros((2, 2)), self.gamma * np.array([math.cos(self.angle), math.sin(self.angle)])


@dataclass(frozen=True)
class Elliptic(AffineField):
    """Elliptic field ``(-alpha (x - cx), -beta (y - cy))``."""

    alpha: float = 1.0
    beta: float = 2.0
    center: tuple[float, float] = (0.0, 0.0)
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", number(self.alpha, "Elliptic.alpha"))
        object.__setattr__(self, "beta", number(self.beta, "Elliptic.beta"))
        object.__setattr__(self, "center", tuple(pair(self.center, "Elliptic.center")))
        _profile(self.profile), _region(self.region)

    def affine(self):
        a = np.diag([-self.alpha, -self.beta])
        return a, -a @ np.asarray(self.center)


@dataclass(frozen=True)
class RadialGravity(AffineField):
    """Radial field plus a constant "gravity" field: ``-beta (p - center) + gravity``."""

    beta: float = 1.0
    gravity: tuple[float, float] = (0.0, -0.1)
    center: tuple[float, float] = (0.0, 0.0)
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", number(self.beta, "RadialGravity.beta"))
        object.__setattr__(self, "gravity", tuple(pair(self.gravity, "RadialGravity.gravity")))
        object.__setattr__(self, "center", tuple(pair(self.center, "RadialGravity.center")))
        _profile(self.profile), _region(self.region)

    def affine(self):
        a = -self.beta * np.eye(2)
        return a, -a @ np.asarray(self.center) + np.asarray(self.gravity)


@dataclass(frozen=True, eq=False)
class Affine(AffineField):
    """A general affine field ``A p + b`` (world frame)."""

    matrix: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        a = np.asarray(self.matrix, dtype=float)
        if a.shape != (2, 2) or not np.all(np.isfinite(a)):
            raise InvalidFieldError(f"Affine.matrix: expected a finite 2x2 matrix, got {self.matrix!r}")
        a = a.copy()
        a.setflags(write=False)
        object.__setattr__(self, "matrix", a)
        object.__setattr__(self, "offset", pair(self.offset, "Affine.offset"))
        _profile(self.profile), _region(self.region)

    def affine(self):
        return np.asarray(self.matrix), np.asarray(self.offset)


@dataclass(frozen=True)
class UnitRadial(_Confinable, Field):
    """Radial field of constant magnitude, ``f(p) = -beta g(t) (p - center)/|p - center|``.

    This is the radial field of Kavraki and Lamiraux (paper ref. [8]) whose "pivot point" the paper
    discusses. Its potential density is ``beta |p - center|``, so a part settles with its *pivot*
    (the point minimizing ``∫ |p - q| dA``, the area's geometric median) on the center. The linear
    radial field of eq. (6) has the centroid as pivot for every part and exerts no torque, so added
    to gravity it cannot orient anything; this one can.

    Parameters
    ----------
    beta : float
        Force per unit area (magnitude of the field everywhere but the center).
    center : (float, float)
        The point all forces point to.
    profile : Profile
        Time factor g(t); Constant for a static field.
    region : Region, optional
        Confine the field to a convex region.

    Notes
    -----
    All lines of action pass through the center, so the torque about the centroid is
    ``T = (center - c) × F``; ``F = -beta ∮ |p - center| n ds`` is exact (:func:`fieldassembly.polygons.radial_integrals`).
    """

    beta: float = 1.0
    center: tuple[float, float] = (0.0, 0.0)
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", number(self.beta, "UnitRadial.beta"))
        object.__setattr__(self, "center", tuple(pair(self.center, "UnitRadial.center")))
        _profile(self.profile), _region(self.region)

    def wrench(self, part: Part, pose, time: float) -> Wrench:
        gain = float(self.profile(time))
        if gain == 0.0:
            return Wrench.zero()
        pose = Pose.coerce(pose)
        rings = part.rings_world(pose)
        if self.region is not None:
            rings = self.region.clip(rings)
            if not rings:
                return Wrench.zero()
        center = np.asarray(self.center)
        force = -self.beta * gain * radial_integrals(rings, center).direction
        torque = _cross(center - part.centroid_world(pose), force)
        return Wrench(force, torque)

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = np.asarray(points_world, dtype=float)
        rel = pts - np.asarray(self.center)
        dist = np.hypot(rel[..., 0], rel[..., 1])
        unit = np.where(dist[..., None] > 0.0, rel / np.where(dist > 0.0, dist, 1.0)[..., None], 0.0)
        values = -self.beta * float(self.profile(time)) * unit
        if self.region is not None:
            values = np.where(self.region.contains(pts)[..., None], values, 0.0)
        return values


def squeeze(angle: float, magnitude: float = 1.0, through=(0.0, 0.0), profile: Profile | None = None) -> "FieldSum":
    """A squeeze field: unit-magnitude force toward the line through ``through`` at ``angle``.

    It is two constant (push) fields, each confined to its own side of the line.
    """
    profile = Constant() if profile is None else profile
    n = np.array([-math.sin(angle), math.cos(angle)])
    offset = float(n @ np.asarray(through, dtype=float))
    toward_minus = Push(magnitude, angle - math.pi / 2.0, profile=profile).within(HalfPlane(-n, -offset))
    toward_plus = Push(magnitude, angle + math.pi / 2.0, profile=profile).within(HalfPlane(n, offset))
    return FieldSum((toward_minus, toward_plus))


@lru_cache(maxsize=64)
def _collapsed_gauss(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapsed-coordinate Gauss rule on the reference triangle (0,0), (1,0), (0,1).

    Gauss–Jacobi (weight 1-u) in u and Gauss–Legendre in v under ``(x, y) = (u, v (1 - u))``:
    exact for polynomials of total degree ``2 order - 1``.
    """
    xj, wj = special.roots_jacobi(order, 1.0, 0.0)
    xl, wl = special.roots_legendre(order)
    u = (1.0 + xj) / 2.0
    v = (1.0 + xl) / 2.0
    wu = wj / 4.0
    wv = wl / 2.0
    uu, vv = np.meshgrid(u, v, indexing="ij")
    points = np.stack([uu.ravel(), (vv * (1.0 - uu)).ravel()], axis=-1)
    weights = np.outer(wu, wv).ravel()
    return points, weights


@lru_cache(maxsize=256)
def _triangulation_local(part: Part) -> np.ndarray:
    polygon = Polygon(part.vertices_local, list(part.holes_local))
    tris = shapely.constrained_delaunay_triangles(polygon)
    out = [np.asarray(t.exterior.coords)[:3] for t in tris.geoms if t.area > 0]
    return np.asarray(out)


@dataclass(frozen=True)
class FunctionField(_Confinable, Field):
    """Any spatial law ``func(x, y, t) -> (fx, fy)`` integrated by quadrature.

    The part is triangulated (constrained Delaunay), each triangle is clipped to the region, and a
    collapsed Gauss rule of ``order`` points per direction is applied (exact for polynomial fields
    of total degree ``2 order - 1``). Use the affine classes where the law is affine: they are exact.

    Parameters
    ----------
    func : callable
        Vectorized: takes arrays ``x, y`` and a float ``t``, returns ``(fx, fy)`` arrays.
    order : int
        Gauss points per direction, 1 to 30.
    profile : Profile
        Extra time factor (defaults to constant 1); ``breakpoints`` come from it.
    """

    func: Callable
    order: int = 4
    profile: Profile = field(default_factory=Constant)
    region: Region | None = None

    def __post_init__(self) -> None:
        if not callable(self.func):
            raise InvalidFieldError(f"FunctionField.func: expected a callable, got {self.func!r}")
        if not isinstance(self.order, int) or not 1 <= self.order <= 30:
            raise InvalidFieldError(f"FunctionField.order: expected an integer in [1, 30], got {self.order!r}")
        _profile(self.profile), _region(self.region)

    def _pieces(self, part: Part, pose: Pose) -> list[np.ndarray]:
        tris = _triangulation_local(part) @ np.array(
            [[math.cos(pose.theta), math.sin(pose.theta)], [-math.sin(pose.theta), math.cos(pose.theta)]]
        ) + np.array([pose.x, pose.y])
        if self.region is None:
            return list(tris)
        pieces = []
        for tri in tris:
            pieces.extend(self.region.clip([tri]))
        return pieces

    def wrench(self, part: Part, pose, time: float) -> Wrench:
        gain = float(self.profile(time))
        if gain == 0.0:
            return Wrench.zero()
        pose = Pose.coerce(pose)
        ref_points, ref_weights = _collapsed_gauss(self.order)
        centroid = part.centroid_world(pose)
        pts_all, w_all = [], []
        for piece in self._pieces(part, pose):
            for k in range(1, len(piece) - 1):
                p0, p1, p2 = piece[0], piece[k], piece[k + 1]
                jac = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1])
                if jac == 0.0:
                    continue
                pts_all.append(p0 + ref_points[:, :1] * (p1 - p0) + ref_points[:, 1:] * (p2 - p0))
                w_all.append(ref_weights * abs(jac))
        if not pts_all:
            return Wrench.zero()
        pts = np.concatenate(pts_all)
        w = np.concatenate(w_all)
        fx, fy = self.func(pts[:, 0], pts[:, 1], time)
        fx = np.broadcast_to(np.asarray(fx, dtype=float), w.shape)
        fy = np.broadcast_to(np.asarray(fy, dtype=float), w.shape)
        force = np.array([w @ fx, w @ fy])
        r = pts - centroid
        torque = float(w @ (r[:, 0] * fy - r[:, 1] * fx))
        return Wrench(force, torque).scaled(gain)

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = np.asarray(points_world, dtype=float)
        fx, fy = self.func(pts[..., 0], pts[..., 1], time)
        values = np.stack(np.broadcast_arrays(np.asarray(fx, float), np.asarray(fy, float)), axis=-1)
        values = values * float(self.profile(time))
        return np.where(self._mask(pts)[..., None], values, 0.0)


@dataclass(frozen=True)
class FieldSum(Field):
    """The sum of several fields; its resultant is the sum of theirs."""

    fields: tuple[Field, ...]

    def __post_init__(self) -> None:
        for i, f in enumerate(self.fields):
            if not isinstance(f, Field):
                raise InvalidFieldError(f"FieldSum.fields[{i}]: expected a Field, got {f!r}")

    def wrench(self, part: Part, pose, time: float) -> Wrench:
        pose = Pose.coerce(pose)
        total = Wrench.zero()
        for f in self.fields:
            total = total + f.wrench(part, pose, time)
        return total

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = np.asarray(points_world, dtype=float)
        return sum((f.force_density(pts, time) for f in self.fields), np.zeros(pts.shape))

    def within(self, region: Region) -> "FieldSum":
        return FieldSum(tuple(f.within(region) for f in self.fields))

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({t for f in self.fields for t in f.breakpoints()}))

    def boundaries(self) -> list[tuple[np.ndarray, float]]:
        out: list[tuple[np.ndarray, float]] = []
        for f in self.fields:
            for normal, offset in f.boundaries():
                if not any(np.allclose(normal, n2) and math.isclose(offset, o2) for n2, o2 in out):
                    out.append((normal, offset))
        return out
