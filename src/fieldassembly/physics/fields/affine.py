"""The affine field laws s(p) = A p + b: radial (eq. 6), curl (eq. 11), push (eq. 16), elliptic, radial plus gravity, general affine; each with its exact resultant.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field

import numpy as np

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.moments import Moments
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.fields.base import (
    Field,
    Wrench,
    _Confinable,
    _points_world,
    _profile,
    _region,
    affine_wrench,
)
from fieldassembly.physics.fields.profiles import Constant, Profile
from fieldassembly.physics.fields.regions import Region
from fieldassembly.validators import number, pair

__all__ = ["AffineField", "Radial", "Curl", "Push", "Elliptic", "RadialGravity", "Affine"]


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
        pts = _points_world(points_world)
        a, b = self.affine()
        values = (pts @ a.T + b) * float(self.profile(time))
        return np.where(self._mask(pts)[..., None], values, 0.0)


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
