"""Fields whose law is not affine: the constant-magnitude radial field (exact), the squeeze field, and the quadrature fallback for any f(x, y, t).

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np
import shapely
from scipy import special
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import radial_integrals
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.base import (
    Field,
    FieldSum,
    Wrench,
    _Confinable,
    _cross,
    _points_world,
    _profile,
    _region,
)
from fieldassembly.physics.fields.profiles import Constant, Profile
from fieldassembly.physics.fields.regions import HalfPlane, Region
from fieldassembly.validators import describe, number, pair

__all__ = ["FunctionField", "squeeze", "UnitRadial"]


@dataclass(frozen=True)
class UnitRadial(_Confinable, Field):
    """Radial field of constant magnitude, ``f(p) = -beta g(t) (p - center)/|p - center|``.

    This is the radial field of Kavraki and Lamiraux (paper ref. [8]) whose "pivot point" the paper
    discusses. Its potential density is ``beta |p - center|``, so a part settles with its *pivot*
    (the point minimizing ``∫ |p - q| dA``, the area's geometric median) on the center. The linear
    radial field of eq. 6 has the centroid as pivot for every part and exerts no torque, so added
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
    ``T = (center - c) × F``; ``F = -beta ∮ |p - center| n ds`` is exact (:func:`fieldassembly.geometry.polygons.radial_integrals`).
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
        pts = _points_world(points_world)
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
    angle = number(angle, "squeeze.angle")
    n = np.array([-math.sin(angle), math.cos(angle)])
    offset = float(n @ pair(through, "squeeze.through"))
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

    def _values(self, x: np.ndarray, y: np.ndarray, time: float, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
        """``func(x, y, t)`` as two float arrays of ``shape``, or InvalidFieldError saying what came."""
        out = self.func(x, y, time)
        try:
            fx, fy = out
            return (np.broadcast_to(np.asarray(fx, dtype=float), shape),
                    np.broadcast_to(np.asarray(fy, dtype=float), shape))
        except (TypeError, ValueError):
            raise InvalidFieldError(f"FunctionField.func: expected (fx, fy), each a number or an array of the "
                                    f"points' shape {shape}, got {describe(out)}") from None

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
        fx, fy = self._values(pts[:, 0], pts[:, 1], time, w.shape)
        force = np.array([w @ fx, w @ fy])
        r = pts - centroid
        torque = float(w @ (r[:, 0] * fy - r[:, 1] * fx))
        return Wrench(force, torque).scaled(gain)

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = _points_world(points_world)
        fx, fy = self._values(pts[..., 0], pts[..., 1], time, pts.shape[:-1])
        values = np.stack((fx, fy), axis=-1)
        values = values * float(self.profile(time))
        return np.where(self._mask(pts)[..., None], values, 0.0)
