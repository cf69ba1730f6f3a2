"""Poses and angles: the frame of a part in the world, and the one angle wrap.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.validators import describe, number, points

__all__ = ["Pose", "to_world", "to_local", "rotation_matrix", "wrap_angle", "wrap_angles", "angle_in_period"]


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
    """:func:`wrap_angle` of every element of an array (the same rounding, element by element).

    Angles within three half turns of 0 are wrapped with one subtraction of ``2 pi``, which is exact there (Sterbenz:
    the difference of two doubles within a factor 2 of each other), so the result is ``math.remainder``'s to the
    bit; the others go through :func:`wrap_angle` itself.
    """
    x = np.asarray(angles, dtype=float)
    two_pi = 2 * math.pi
    near = np.abs(x) < 3 * math.pi
    if not near.all():
        return _WRAP(x)[()]
    out = np.where(x > math.pi, x - two_pi, np.where(x <= -math.pi, x + two_pi, x))
    # a half turn is +pi (as wrap_angle's: remainder's -pi is returned as pi)
    out = np.where(out == -math.pi, math.pi, out)
    return out[()]


_WRAP = np.vectorize(wrap_angle, otypes=[float])


def rotation_matrix(theta: float) -> np.ndarray:
    """The 2×2 counter-clockwise rotation by ``theta`` radians."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _points(value, where: str) -> np.ndarray:
    return points(value, where, InvalidGeometryError)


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
        try:
            values = list(np.asarray(pose, dtype=float).ravel())
        except (TypeError, ValueError):
            raise InvalidGeometryError(f"pose: expected a Pose or (x, y, theta) numbers, "
                                       f"got {describe(pose)}") from None
        if len(values) != 3:
            raise InvalidGeometryError(f"pose: expected (x, y, theta), got {len(values)} numbers")
        return cls(*values)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta])

    def to_world(self, points_local: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map points given in the part's frame to world coordinates."""
        pts = _points(points_local, "points_local")
        return pts @ rotation_matrix(self.theta).T + np.array([self.x, self.y])

    def to_local(self, points_world: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Map world points into the part's frame."""
        pts = _points(points_world, "points_world")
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
