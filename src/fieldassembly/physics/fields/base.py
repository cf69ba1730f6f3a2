"""What every field is: the resultant (:class:`Wrench`), the :class:`Field` interface, the exact resultant of an
affine law on a region (:func:`affine_wrench`, docs/notes.md "Resultants of affine fields"), confinement, and sums.

Conventions: ``docs/conventions.md``; the overview: :mod:`fieldassembly.physics.fields`.

How a resultant is evaluated (the fast path): a field builds, once, its *evaluation plan*: its
leaves, sums flattened, each affine law as six floats with the keys of its region's lines (every
distinct line of the whole sum gets one key), and two pieces of one law on the two sides of a line
merged into one. Each call places the part once (a :class:`~fieldassembly.geometry.part.PartAtPose`:
world centroid, ``R J Rᵀ``, world rings, vertex distances to a line, clipped moments, each computed at
most once) and adds the leaves' resultants in floats. A leaf whose region holds the whole part takes
the closed form of the part's world moments, with no clipping; a straddling leaf clips the part's
rings by the lines that cut it (leaves cut by the same lines share the piece); the containment test
is a float test on the centroid's disk, then on the vertices. Fields without a fast path are evaluated
through their own ``wrench``; :func:`resultant_floats` is the entry point of the engines' inner loops.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Sequence

import numpy as np

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.moments import Moments
from fieldassembly.geometry.part import Part, PartAtPose
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.fields.profiles import Profile, _time
from fieldassembly.physics.fields.regions import Region, _intersect
from fieldassembly.validators import points

__all__ = ["Wrench", "Field", "FieldSum", "affine_wrench", "resultant_floats"]


def _points_world(value) -> np.ndarray:
    """World points as a float array of shape (..., 2), or InvalidFieldError naming what came."""
    return points(value, "points_world", InvalidFieldError)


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

    def _plan_leaves(self, lines: "_Lines") -> list:
        """This field's leaves in an evaluation plan (module docstring); by default, its own ``wrench``."""
        return [_FieldNode(self)]

    @cached_property
    def _evaluation_plan(self):
        """The root node of this field's evaluation plan: ``evaluate(at, time) -> (Fx, Fy, T)``."""
        return _build_plan(self)


class _Lines:
    """The distinct half-planes of the regions in one evaluation plan; a line's key is its index."""

    def __init__(self) -> None:
        self.lines: list[tuple[float, float, float]] = []
        self._keys: dict[tuple[float, float, float], int] = {}

    def keys_of(self, region: Region) -> tuple[int, ...]:
        """The keys of a region's lines, in the region's order."""
        out = []
        for line in region.lines:
            key = self._keys.get(line)
            if key is None:
                key = self._keys[line] = len(self.lines)
                self.lines.append(line)
            out.append(key)
        return tuple(out)

    def complementary(self, a: int, b: int) -> bool:
        """Whether lines ``a`` and ``b`` bound the two closed sides of one line (``n p <= o``, ``-n p <= -o``)."""
        (ax, ay, ao), (bx, by, bo) = self.lines[a], self.lines[b]
        return ax == -bx and ay == -by and ao == -bo


def _build_plan(field: Field):
    """The evaluation plan of a field, as its root node: its leaves, flattened, complementary pieces merged.

    Two leaves of one law and profile on ``R ∩ H`` and ``R ∩ H'``, H and H' the two sides of one line,
    act as one leaf on R (their pieces tile R's piece; the line has no area). A dock confined to both
    sides of a stage's dividing line then costs one leaf, and a part straddling that line inside one
    corridor piece takes the closed form instead of two clips.
    """
    lines = _Lines()
    leaves = list(field._plan_leaves(lines))
    merged = True
    while merged:
        merged = False
        for i in range(len(leaves)):
            for j in range(i + 1, len(leaves)):
                union = leaves[i].merged_with(leaves[j], lines)
                if union is not None:
                    leaves[i] = union
                    del leaves[j]
                    merged = True
                    break
            if merged:
                break
    return leaves[0] if len(leaves) == 1 else _SumNode(tuple(leaves))


def resultant_floats(field: Field, part: Part, x: float, y: float, theta: float,
                     time: float) -> tuple[float, float, float]:
    """``field.wrench(part, Pose(x, y, theta), time)`` as three floats: the engines' inner loops.

    Parameters
    ----------
    field : Field
    part : Part
    x, y, theta : float
        The pose of the part's frame (length units, radians).
    time : float
        On the field's clock.

    Returns
    -------
    (Fx, Fy, T) : floats
        The force (world frame) and the torque about the part's centroid, as :meth:`Field.wrench`; no
        :class:`Pose` or :class:`Wrench` is built on the fast path.

    Raises
    ------
    InvalidGeometryError
        For a non-finite pose, as :class:`Pose` does.
    """
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
        Pose(x, y, theta)
    try:
        root = field._evaluation_plan
    except TypeError:        # a Field subclass without an instance dictionary cannot cache its plan
        root = _build_plan(field)
    return root.evaluate(PartAtPose(part, x, y, theta), time)


class _FieldNode:
    """A leaf evaluated through its field's own ``wrench`` (a law without a fast path)."""

    __slots__ = ("field",)

    def __init__(self, field: Field):
        self.field = field

    def evaluate(self, at: PartAtPose, time: float) -> tuple[float, float, float]:
        w = self.field.wrench(at.part, at.pose, time)
        return float(w.force_world[0]), float(w.force_world[1]), float(w.torque)

    def merged_with(self, other, lines: _Lines):
        return None


class _SumNode:
    """A sum: its leaves' resultants added in order."""

    __slots__ = ("children",)

    def __init__(self, children: tuple):
        self.children = children

    def evaluate(self, at: PartAtPose, time: float) -> tuple[float, float, float]:
        fx = fy = torque = 0.0
        for child in self.children:
            x, y, t = child.evaluate(at, time)
            fx += x
            fy += y
            torque += t
        return fx, fy, torque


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
    docs/notes.md, "Resultants of affine fields": ``F = S_R (A c_R + b)`` and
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


def _profile(profile) -> Profile:
    if not isinstance(profile, Profile):
        raise InvalidFieldError(f"profile: expected a Profile (Constant, FadeOut, UserProfile), got {profile!r}")
    return profile


def _region(region) -> Region | None:
    if region is not None and not isinstance(region, Region):
        raise InvalidFieldError(f"region: expected a Region or None, got {region!r}")
    return region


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
        fx, fy, torque = self._evaluation_plan.evaluate(PartAtPose(part, pose.x, pose.y, pose.theta, pose), _time(time))
        return Wrench(np.array([fx, fy]), torque)

    def _plan_leaves(self, lines: _Lines) -> list:
        return [leaf for f in self.fields for leaf in f._plan_leaves(lines)]

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = _points_world(points_world)
        return sum((f.force_density(pts, time) for f in self.fields), np.zeros(pts.shape))

    def within(self, region: Region) -> "FieldSum":
        return FieldSum(tuple(f.within(region) for f in self.fields))

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({t for f in self.fields for t in f.breakpoints()}))

    def boundaries(self) -> list[tuple[np.ndarray, float]]:
        out: list[tuple[np.ndarray, float]] = []
        seen: list[tuple[float, float, float]] = []
        for f in self.fields:
            for normal, offset in f.boundaries():
                nx, ny = float(normal[0]), float(normal[1])
                # np.allclose on the normals (rtol 1e-5, atol 1e-8) and math.isclose on the offsets, in floats
                if not any(abs(nx - mx) <= 1e-8 + 1e-5 * abs(mx) and abs(ny - my) <= 1e-8 + 1e-5 * abs(my)
                           and math.isclose(offset, mo) for mx, my, mo in seen):
                    out.append((normal, offset))
                    seen.append((nx, ny, offset))
        return out
