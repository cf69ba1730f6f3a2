"""Separating interlocked parts: a push confined to a corridor that holds one part and not the other.

Conventions: ``docs/conventions.md``. Where the two parts' convex hulls meet at the start (one part partly inside a
cavity of the other) no dividing line separates them (:mod:`fieldassembly.assembly.planning.separation`). Then one
part, the *mover*, slides out first: a dynamic push (eq. 16) of the distance that clears the two hulls by a margin
(eq. 17 inverted, ``gamma = d k / G``), confined to the mover's padded swept area with the other part, grown by a
clearance, cut out (the seating's corridor, :func:`~fieldassembly.assembly.planning.seating.corridor_pieces`). The
mover lies wholly inside the corridor while it slides, so it feels the whole push and no torque (a uniform field):
it translates by exactly ``d``; the other part lies outside the corridor and feels nothing, so it stays where it
is. :func:`plan_extraction` tries both parts as the mover and :data:`EXTRACTION_DIRECTIONS` directions, and keeps
the shortest slide whose swept area keeps twice the clearance from the other part and stays inside the workspace.
The clearance is the seating corridor's, or a quarter of the parts' distance at the start where they start closer;
parts that touch cannot be slid apart this way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely import affinity
from shapely.geometry import Polygon

from fieldassembly.assembly.planning.kinds import NoField, PushKind
from fieldassembly.assembly.planning.kinds.composite import Corridor, CorridorKind
from fieldassembly.assembly.planning.plan import PartMotion, StageKind, StagePlan
from fieldassembly.assembly.planning.seating import corridor_clearance, corridor_pieces
from fieldassembly.assembly.planning.stages import PlanningState, design_push
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, DividingLine, Role, Side
from fieldassembly.geometry.polygons import swept_translation
from fieldassembly.physics.fields.profiles import FadeOut

__all__ = ["Extraction", "plan_extraction", "extraction_stage", "EXTRACTION_DIRECTIONS", "HULL_GAP_RADII"]

EXTRACTION_DIRECTIONS = 32
"""Directions (evenly over a turn) in which :func:`plan_extraction` tries to slide a part out."""

HULL_GAP_RADII = 0.05
"""The gap the slide leaves between the two convex hulls, in the larger part's radius (room for a separating line
of that margin)."""


@dataclass(frozen=True)
class Extraction:
    """A planned slide: which part moves, along which unit ``direction``, how far, and the corridor that confines it."""

    mover: Role
    direction: np.ndarray
    distance: float
    corridor: Corridor


def _clearing_distance(mover: Polygon, other: Polygon, n: np.ndarray, gap: float, reach: float) -> float | None:
    """The least slide along ``n`` after which the mover's hull is ``gap`` from the other's (bisection), or None
    beyond ``reach``."""
    a, b = mover.convex_hull, other.convex_hull

    def clear(d: float) -> bool:
        return affinity.translate(a, *(d * n)).distance(b) >= gap

    if not clear(reach):
        return None
    lo, hi = 0.0, reach
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if clear(mid) else (mid, hi)
    return hi


def plan_extraction(problem: AssemblyProblem, polygons: dict) -> Extraction | None:
    """The shortest slide that clears the two hulls (module docstring), or None when no slide does.

    Parameters
    ----------
    problem : AssemblyProblem
    polygons : dict
        ``{Role: Polygon}``: each part at its start position and sensed angle (world frame).
    """
    ws = problem.workspace
    region = ws.polygon().buffer(1e-9 * ws.size)
    apart = polygons[Role.INSERTING].distance(polygons[Role.INSERTED])
    if apart <= 0.0:
        return None
    # the corridor keeps its clearance from the other part, and P1 starts inside it: at most a quarter of the gap
    clearance = min(corridor_clearance(problem.inserting, problem.inserted), 0.25 * apart)
    gap = HULL_GAP_RADII * problem.length_scale
    best = None
    for mover in ROLES:
        other = Role.INSERTED if mover is Role.INSERTING else Role.INSERTING
        grown = polygons[other].buffer(clearance, join_style="mitre", mitre_limit=10.0)
        for phi in np.linspace(0.0, 2.0 * math.pi, EXTRACTION_DIRECTIONS, endpoint=False):
            n = np.array([math.cos(phi), math.sin(phi)])
            d = _clearing_distance(polygons[mover], polygons[other], n, gap, ws.size)
            if d is None or (best is not None and d >= best[1]):
                continue
            swept = swept_translation(polygons[mover], tuple(d * n))
            if swept.distance(polygons[other]) < 2.0 * clearance or not region.contains(swept):
                continue
            best = (mover, d, n, grown)
    if best is None:
        return None
    mover, d, n, grown = best
    pad = 0.5 * clearance
    pieces = corridor_pieces(polygons[mover], grown, d * n, n, pad, ws.size)
    c0 = np.asarray(polygons[mover].centroid.coords[0])
    return Extraction(mover, n, float(d), Corridor(pieces, tuple(c0), tuple(n), float(d), pad, clearance))


def extraction_stage(state: PlanningState, extraction: Extraction, starts: dict, planner) -> tuple[StagePlan, dict]:
    """The slide as a stage, and the parts' centroids at its end.

    The stage's dividing line lies beyond the workspace (every part in its left half plane): the corridor, not a
    half plane, confines the push, and the other part, outside it, is modelled as free (:class:`NoField`).
    """
    problem = state.problem
    mover = extraction.mover
    tau = state.settings.push_tau
    tol = state.settings.settle_fraction * problem.tolerance.position
    design = design_push(problem.part(mover), extraction.distance * extraction.direction, tol, problem.damping,
                         FadeOut(tau=tau))
    angle = math.atan2(extraction.direction[1], extraction.direction[0])
    push = PushKind(design.magnitude, angle, extraction.distance, tau)
    ends = dict(starts)
    ends[mover] = np.asarray(starts[mover]) + extraction.distance * extraction.direction
    line = DividingLine(0.0, problem.workspace.size)
    other = Role.INSERTED if mover is Role.INSERTING else Role.INSERTING
    parts = {mover: PartMotion(Side.LEFT), other: PartMotion(Side.LEFT, model=NoField())}
    poses = {r: problem.part(r).pose_from_centroid(ends[r], state.angle[r]) for r in ROLES}
    stage = StagePlan("extraction", StageKind.SEPARATION, {Side.LEFT: CorridorKind(push, extraction.corridor),
                                                           Side.RIGHT: NoField()},
                      {f"gamma_e{mover.key}": design.magnitude}, f"FadeOut(tau={tau:g})", design.duration, poses,
                      parts, line, planner)
    return stage, ends
