"""Section 4's guarantee: a final push succeeds from every start of the uncertainty disk when the disk lies inside the preimage.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Point

from fieldassembly.errors import UncertaintyError
from fieldassembly.geometry.polygons import check_polygonal, rings_of
from fieldassembly.studies.uncertainty.backprojection import Backprojection, backproject
from fieldassembly.studies.uncertainty.cones import BoundaryPiece
from fieldassembly.studies.uncertainty.cspace import CSpace
from fieldassembly.validators import nonnegative

__all__ = ["Guarantee", "check_guarantee", "FinalPushAnalysis", "analyze_final_push"]


# ----------------------------------------------------------------------------------------------
# Guarantee check
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Guarantee:
    """Whether the uncertainty disk about the start lies in the preimage.

    Attributes
    ----------
    guaranteed : bool
        The disk of radius ``radius`` about ``start`` is inside the preimage (section 4.2).
    margin : float
        Signed distance from the disk to the preimage boundary: the start's signed distance
        (positive inside) minus the radius. ``guaranteed`` iff ``margin >= 0``.
    start : (2,) array
    radius : float
    inside : bool
        Whether the start itself is in the preimage.
    distance : float
        Distance from the start to the preimage boundary.
    nearest_point : (2,) array or None
        Where the growing disk first touches the boundary.
    crossed : BoundaryPiece or None
        The boundary piece through that point: the one the disk would cross first.
    """

    guaranteed: bool
    margin: float
    start: np.ndarray
    radius: float
    inside: bool
    distance: float
    nearest_point: np.ndarray | None
    crossed: BoundaryPiece | None

    @property
    def crossed_kind(self) -> str:
        """``"goal edge"``, ``"obstacle edge"``, ``"ray"``, ``"workspace bound"`` or ``"none"``."""
        return self.crossed.kind if self.crossed is not None else "none"


def _boundary_pieces_of(geometry) -> tuple[BoundaryPiece, ...]:
    out = []
    for ring in rings_of(geometry):
        for a, b in zip(ring, np.roll(ring, -1, axis=0)):
            out.append(BoundaryPiece(a.copy(), b.copy(), "boundary", "unlabelled preimage boundary"))
    return tuple(out)


def check_guarantee(preimage, start, radius: float, *, obstacles=None) -> Guarantee:
    """Check whether the assembly is guaranteed: the disk of radius r about the start in the preimage.

    Parameters
    ----------
    preimage : Backprojection, Polygon or MultiPolygon
        A :class:`Backprojection` gives labelled boundary pieces and its C-obstacle; a bare
        geometry gives pieces labelled ``"boundary"``.
    start : (2,) array_like
        Nominal reference point at the start of the final push.
    radius : float
        The position uncertainty ``r`` >= 0.
    obstacles : Polygon or MultiPolygon, optional
        The C-obstacle, to reject a start inside it (taken from a :class:`Backprojection`).

    Returns
    -------
    Guarantee

    Raises
    ------
    UncertaintyError
        For a negative radius, a non-finite start, or a start inside the C-obstacle.
    """
    r = nonnegative(radius, "check_guarantee.radius (r)", UncertaintyError)
    p = np.asarray(start, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise UncertaintyError(f"check_guarantee.start: expected a finite point (x, y), got {start!r}")
    if isinstance(preimage, Backprojection):
        geometry, pieces = preimage.preimage, preimage.boundary
        obstacles = preimage.obstacles if obstacles is None else obstacles
    else:
        geometry = check_polygonal(preimage, "check_guarantee.preimage", UncertaintyError, allow_empty=True)
        pieces = _boundary_pieces_of(geometry)
    point = Point(p)
    if obstacles is not None and not obstacles.is_empty and obstacles.contains(point):
        depth = obstacles.boundary.distance(point)
        raise UncertaintyError(
            f"check_guarantee.start: expected a point outside the C-obstacle, got ({p[0]:.6g}, {p[1]:.6g}), "
            f"which lies inside it at depth {depth:.6g}")
    if geometry.is_empty:
        return Guarantee(False, -math.inf, p, r, False, math.inf, None, None)
    inside = bool(geometry.covers(point))
    distance = float(geometry.boundary.distance(point))
    margin = (distance if inside else -distance) - r
    crossed, nearest = None, None
    if pieces:
        a = np.array([pc.start for pc in pieces])
        b = np.array([pc.end for pc in pieces])
        ab = b - a
        denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / denom, 0.0, 1.0)
        foot = a + t[:, None] * ab
        dist = np.hypot(*(foot - p).T)
        i = int(np.argmin(dist))
        crossed, nearest = pieces[i], foot[i]
    return Guarantee(margin >= 0.0, margin, p, r, inside, distance, nearest, crossed)


# ----------------------------------------------------------------------------------------------
# The final push of an assembly
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FinalPushAnalysis:
    """Section 4.2 end to end: C-space, preimage of the goal kernel, and the guarantee.

    Attributes
    ----------
    cspace : CSpace
    backprojection : Backprojection or None
        None when the C-space has no usable goal kernel.
    guarantee : Guarantee or None
        None when no start was given or there is no preimage.
    guaranteed : bool
    reason : str
    """

    cspace: CSpace
    backprojection: Backprojection | None
    guarantee: Guarantee | None
    guaranteed: bool
    reason: str


def analyze_final_push(cspace: CSpace, direction, start=None) -> FinalPushAnalysis:
    """Backproject the goal kernel for the final push and check the start's uncertainty disk.

    Parameters
    ----------
    cspace : CSpace
        From :func:`fieldassembly.studies.uncertainty.build_cspace`; its model supplies ``r``, ``eps``
        and ``mu``.
    direction : float or (2,) array_like
        Commanded push direction (angle in rad, or a vector).
    start : (2,) array_like, optional
        Nominal reference point (P1's centroid) at the start of the push.

    Returns
    -------
    FinalPushAnalysis
        An empty kernel or a disk outside the preimage is a normal outcome, explained in
        ``reason``.

    Raises
    ------
    UncertaintyError
        For a start inside the C-obstacle, or a bad direction.
    """
    if not cspace.feasible:
        return FinalPushAnalysis(cspace, None, None, False, cspace.reason)
    model = cspace.model
    bp = backproject(cspace.goal_kernel, cspace.c_obstacle, direction, model.velocity_uncertainty,
                     model.friction)
    if start is None:
        return FinalPushAnalysis(cspace, bp, None, False, "no start given: preimage only")
    guarantee = check_guarantee(bp, start, model.position_uncertainty)
    if guarantee.guaranteed:
        reason = (f"guaranteed: the uncertainty disk (r = {guarantee.radius:.4g}) lies in the preimage with "
                  f"margin {guarantee.margin:.4g}")
    else:
        reason = (f"not guaranteed: the uncertainty disk (r = {guarantee.radius:.4g}) crosses the preimage "
                  f"boundary ({guarantee.crossed_kind}"
                  f"{': ' + guarantee.crossed.detail if guarantee.crossed is not None else ''}) "
                  f"by {-guarantee.margin:.4g}")
    return FinalPushAnalysis(cspace, bp, guarantee, guarantee.guaranteed, reason)
