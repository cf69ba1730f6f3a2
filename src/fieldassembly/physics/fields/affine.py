"""The affine field laws s(p) = A p + b: radial (eq. 6), curl (eq. 11), push (eq. 16), elliptic, radial plus gravity, general affine; each with its exact resultant.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.moments import Moments
from fieldassembly.geometry.part import Part, PartAtPose
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.fields.base import Field, Wrench, _Confinable, _Lines, _points_world, _profile, _region
from fieldassembly.physics.fields.profiles import Constant, Profile, _time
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
        gain = self.profile.value_at(_time(time))
        if gain == 0.0:
            return Wrench.zero()
        pose = Pose.coerce(pose)
        at = PartAtPose(part, pose.x, pose.y, pose.theta, pose)
        fx, fy, torque = self._own_node.evaluate_at_gain(at, gain)
        return Wrench(np.array([fx, fy]), torque)

    @cached_property
    def _own_node(self) -> "_AffineNode":
        """This law alone as a leaf (its ``wrench``; sums build their own leaves)."""
        return _AffineNode.of(self, _Lines())

    def _plan_leaves(self, lines: _Lines) -> list:
        if type(self).wrench is not AffineField.wrench:       # a subclass with its own resultant
            return super()._plan_leaves(lines)
        return [_AffineNode.of(self, lines)]

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = _points_world(points_world)
        a, b = self.affine()
        values = (pts @ a.T + b) * float(self.profile(time))
        return np.where(self._mask(pts)[..., None], values, 0.0)


class _AffineNode:
    """An affine law in an evaluation plan: ``g(t) (A p + b)`` on the part, or on its piece in a region.

    The resultant is docs/notes.md's closed form, ``F = S_R (A c_R + b)`` and
    ``T = (c_R - c) × F + A_yx J_Rxx - A_xy J_Ryy + (A_yy - A_xx) J_Rxy``, on the moments of the whole
    part when the region holds it, and of the clipped piece when the part straddles the region's lines.
    """

    __slots__ = ("profile", "law", "keys", "lines")

    def __init__(self, profile: Profile, law: tuple, keys: tuple | None, lines: list):
        self.profile = profile
        self.law = law
        self.keys = keys
        self.lines = lines

    @classmethod
    def of(cls, fld: AffineField, lines: _Lines) -> "_AffineNode":
        a, b = fld.affine()
        law = (float(a[0, 0]), float(a[0, 1]), float(a[1, 0]), float(a[1, 1]), float(b[0]), float(b[1]))
        return cls(fld.profile, law, None if fld.region is None else lines.keys_of(fld.region), lines.lines)

    def merged_with(self, other, lines: _Lines) -> "_AffineNode | None":
        """One leaf for this and ``other`` when they are one law on the two sides of a line, else None."""
        if not isinstance(other, _AffineNode) or self.keys is None or other.keys is None:
            return None
        if self.law != other.law or self.profile != other.profile:
            return None
        mine, theirs = set(self.keys) - set(other.keys), set(other.keys) - set(self.keys)
        if len(mine) != 1 or len(theirs) != 1 or not lines.complementary(mine.pop(), next(iter(theirs))):
            return None
        keys = tuple(k for k in self.keys if k in other.keys)
        return _AffineNode(self.profile, self.law, keys or None, self.lines)

    def evaluate(self, at: PartAtPose, time: float) -> tuple[float, float, float]:
        gain = self.profile.value_at(time)
        if gain == 0.0:
            return 0.0, 0.0, 0.0
        return self.evaluate_at_gain(at, gain)

    def evaluate_at_gain(self, at: PartAtPose, gain: float) -> tuple[float, float, float]:
        """The resultant where the time profile is ``gain``, as ``(Fx, Fy, T)`` floats."""
        a00, a01, a10, a11, b0, b1 = self.law
        cx, cy = at.centroid_x, at.centroid_y
        piece = self._piece(at)
        if piece is _WHOLE:
            area = at.area
            jxx, jyy, jxy = at.second_moments_world()
            fx = area * (a00 * cx + a01 * cy + b0)
            fy = area * (a10 * cx + a11 * cy + b1)
            torque = a10 * jxx - a01 * jyy + (a11 - a00) * jxy       # c_R = c: no lever arm
        else:
            area, rx, ry, jxx, jyy, jxy = piece
            if area == 0.0:
                return 0.0, 0.0, 0.0
            px, py = cx + rx, cy + ry
            fx = area * (a00 * px + a01 * py + b0)
            fy = area * (a10 * px + a11 * py + b1)
            torque = (rx * fy - ry * fx) + a10 * jxx - a01 * jyy + (a11 - a00) * jxy
        return fx * gain, fy * gain, torque * gain

    def _piece(self, at: PartAtPose):
        """``_WHOLE`` when the region holds the part, else the moments of the piece inside it.

        The verdicts of ``Region.classify`` on the shell's vertices: a line with every vertex on or
        beyond it, one strictly, leaves nothing; a line with no vertex beyond it does not cut; the
        part is clipped by the lines that cut it, in the region's order. Each line is tried first on
        the disk about the centroid that holds the part; only the lines the disk straddles are
        tried on the vertices (whose distances the leaves of a sum share).
        """
        if self.keys is None:
            return _WHOLE
        cx, cy, r = at.centroid_x, at.centroid_y, at.radius
        lines = self.lines
        slack = 1e-12 * at.scale            # far above the rounding of a vertex's distance to a line
        near = []
        for key in self.keys:
            nx, ny, offset = lines[key]
            d = nx * cx + ny * cy - offset
            margin = r + slack + 1e-12 * abs(offset)
            if d > margin:
                return _NOTHING
            if d >= -margin:
                near.append(key)
        cuts = []
        for key in near:
            nx, ny, offset = lines[key]
            shell = at.distances(key, nx, ny, offset)[0]
            if max(shell) > 0.0:
                if min(shell) >= 0.0:
                    return _NOTHING
                cuts.append(key)
        if not cuts:
            return _WHOLE
        return at.clipped_moments(tuple(cuts), lines)


_WHOLE = object()
_NOTHING = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class Radial(AffineField):
    """Radial field ``-beta (p - center)``, eq. 6, with stiffness ``beta`` > 0."""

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
    """Curl field ``beta rot90(p - center)``, eq. 11 with the profile as its time factor."""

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
    """Uniform push ``gamma n(angle)`` with ``n = (cos angle, sin angle)``, eq. 16."""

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
