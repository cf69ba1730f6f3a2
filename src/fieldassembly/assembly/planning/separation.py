"""The paper's part separation: a stage that moves two parts into different half planes first.

Conventions: ``docs/conventions.md``. The paper's strategy assumes one part in each half plane of ``x = 0``
(assumption 1) and names the other case an open question: "a part separation preprocessing is needed to
move the two parts to different half planes" (section 5). :class:`SeparationPlanner` is that preprocessing,
for starts whose convex hulls are disjoint (both parts in one half plane, a part over ``x = 0``, or anywhere):

1. **The dividing line.** The field's dividing line is programmable. Among the lines that separate the two
   hulls, the one of largest margin is the perpendicular bisector of the hulls' closest points (the
   hard-margin separator of two convex sets); :func:`separating_lines` lists it first, then the separating
   lines at other angles, each at the middle of its gap (from the hulls' support functions), by margin.
2. **The stage.** In the frame of that line, each part is moved by a radial field (eq. 6) confined to its
   half plane of the line, about a goal point chosen by a small linear program (:func:`goal_point`): the part
   at the goal lies inside its assigned half plane of ``x = 0`` and inside its half plane of the line, and the
   straight path of its centroid from the start through the goal to the first overshoot (eqs. 8-9; the
   centroid of a part released from rest under a radial field moves on the line through the start and the
   field's centre, and no later extremum exceeds the first) keeps the part's hull inside the workspace and
   inside its half plane of the line. The two parts are therefore never in each other's field, never over
   the line, and never in contact. The radial field exerts no torque (eq. 10), so the angles stay the sensed
   ones. Where the paper's stiffness overshoots too far, the critically damped stiffness ``k^2 / (4 rho)``
   (no overshoot) is tried; where no goal fits, the next line.
3. **Then the paper.** From the stage's end each part lies in its own half plane of ``x = 0``, and the paper's
   strategy runs unchanged: centering, rotation, push, to the problem's targets.

The planner uses the parts' sensed start positions (like the sensed angles of assumption 2); this stage is
the only one that does. Where the hulls meet (interlocked parts) no line separates them: one part first slides
out of the other in a corridor (:mod:`fieldassembly.assembly.planning.extraction`), then the stages above run.
``docs/strategies.md`` gives the method's limits in numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy import optimize
from shapely import affinity
from shapely.geometry import Polygon

from fieldassembly.assembly.planning.extraction import extraction_stage, plan_extraction
from fieldassembly.assembly.planning.kinds import RadialKind
from fieldassembly.assembly.planning.plan import PartMotion, StageKind, StagePlan
from fieldassembly.assembly.planning.stages import PlanningState, StagePlanner
from fieldassembly.assembly.problem import PAPER_LINE, ROLES, AssemblyProblem, DividingLine, Role, Side
from fieldassembly.physics import closed_form as cf

__all__ = ["SeparationPlanner", "SeparationGoal", "separating_lines", "goal_point", "start_hulls",
           "LINE_ANGLES", "MIN_MARGIN_TOLERANCES", "middle_line", "needs_separation"]

MIN_MARGIN_TOLERANCES = 10.0
"""The least margin of a separation goal, in position tolerances: the stage settles to a tenth of one
(``PlannerSettings.settle_fraction``), so each part ends well inside its half plane of ``x = 0``."""

LINE_ANGLES = 72
"""How many line angles (over a half turn) :func:`separating_lines` tries after the one of largest margin."""


@dataclass(frozen=True)
class SeparationGoal:
    """Where a part goes in the separation stage, and how.

    Attributes
    ----------
    center : (2,) array
        The radial field's centre: the part's centroid at the stage's end.
    stiffness : float
        beta_r of the radial field.
    margin : float
        The smallest distance (length) by which the part's hull, at the goal and at the first overshoot, stays
        inside the regions it must stay in there (the linear program's objective; the start is where it is).
    overshoot : float
        The first overshoot past the goal as a fraction of the start's distance to it (docs/notes.md).
    """

    center: np.ndarray
    stiffness: float
    margin: float
    overshoot: float


def start_hulls(problem: AssemblyProblem, theta: dict | None = None) -> dict:
    """``{Role: Polygon}``: the convex hull of each part at its start position and its (sensed) angle."""
    theta = theta or {r: problem.sensed_theta(r) for r in ROLES}
    out = {}
    for r in ROLES:
        part = problem.part(r)
        c = part.centroid_world(problem.pose(r))
        out[r] = part.polygon_world(part.pose_from_centroid(c, theta[r])).convex_hull
    return out


def _support(vertices: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``max_v n · v`` of a vertex set for each row of ``normals`` (the support function)."""
    return np.max(normals @ vertices.T, axis=1)


def separating_lines(first: Polygon, second: Polygon, angles: int = LINE_ANGLES) -> list[tuple[DividingLine, float]]:
    """The lines that separate two disjoint convex polygons, ``first`` on their left, by margin (largest first).

    Parameters
    ----------
    first, second : Polygon
        Convex polygons (world frame).
    angles : int
        Line angles tried after the largest-margin line, evenly over the half turn of normals that can
        separate ``first`` (left) from ``second`` (right).

    Returns
    -------
    list of (DividingLine, margin)
        Each line at the middle of its gap, ``margin`` the distance from the line to either polygon.
        Empty when the polygons intersect.

    Examples
    --------
    >>> import shapely
    >>> line, margin = separating_lines(shapely.box(-3, 0, -1, 1), shapely.box(2, 0, 4, 1))[0]
    >>> round(line.angle, 9), round(line.offset, 9), round(margin, 9)   # x = 0.5, 1.5 from each box
    (0.0, 0.5, 1.5)
    """
    if first.intersects(second):
        return []
    p, q = shapely.shortest_line(first, second).coords
    gap = np.asarray(q) - np.asarray(p)
    best = math.atan2(gap[1], gap[0])
    va = np.asarray(first.exterior.coords)[:-1]
    vb = np.asarray(second.exterior.coords)[:-1]
    phi = best + np.linspace(-0.5 * math.pi, 0.5 * math.pi, angles + 1)[1:-1]
    phi = np.concatenate([[best], phi[np.abs(phi - best) > 1e-12]])
    normals = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    left = _support(va, normals)                   # max n·p over the first polygon
    right = -_support(vb, -normals)                # min n·p over the second polygon
    out = [(DividingLine(float(a), float(0.5 * (lo + hi))), float(0.5 * (hi - lo)))
           for a, lo, hi in zip(phi, left, right) if hi > lo]
    first_line = out[:1]
    return first_line + sorted(out[1:], key=lambda item: -item[1])


def _constraints(normals: np.ndarray, offsets: np.ndarray, hull_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The centroids keeping a hull (vertices relative to the centroid) inside ``n_i · p <= b_i``:
    ``n_i · c <= b_i - h(n_i)`` with ``h`` the hull's support function."""
    return normals, offsets - _support(hull_local, normals)


def _regions(problem: AssemblyProblem, line: DividingLine, line_side: Side, goal_line: DividingLine,
             goal_side: Side):
    """Half planes ``n · p <= b`` (unit normals) of the workspace and of a half plane of ``line`` (the path
    region), and of those and a half plane of ``goal_line`` (the goal region): ``(normals, offsets)`` of each."""
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    box_n = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    box_b = np.array([w, w, h, h])
    s = line_side.sign
    path_n = np.vstack([box_n, s * line.normal])
    path_b = np.concatenate([box_b, [s * line.offset]])
    g = goal_side.sign
    goal_n = np.vstack([path_n, g * goal_line.normal])
    goal_b = np.concatenate([path_b, [g * goal_line.offset]])
    return (path_n, path_b), (goal_n, goal_b)


def goal_point(problem: AssemblyProblem, role: Role, c0, hull: Polygon, line: DividingLine, line_side: Side,
               goal_line: DividingLine, goal_side: Side, stiffness: float) -> SeparationGoal | None:
    """The radial centre of largest margin that takes a part into ``goal_side`` of ``goal_line`` without leaving
    ``line_side`` of ``line``.

    A linear program in the goal ``g`` and the margin ``t``: maximize ``t`` subject to the part's hull at ``g``
    lying ``t`` inside the workspace, its half plane of ``line`` and its half plane of ``goal_line``, and its hull
    at the first overshoot ``g - r (c0 - g)`` lying ``t`` inside the workspace and its half plane of ``line`` (the
    path from the start ``c0`` lies in between: the regions are convex). ``r`` is the overshoot ratio of
    ``stiffness`` (docs/notes.md). None when the best margin is below :data:`MIN_MARGIN_TOLERANCES` position
    tolerances.
    """
    part = problem.part(role)
    c0 = np.asarray(c0, dtype=float)
    rel = np.asarray(hull.exterior.coords)[:-1] - c0
    r = cf.centering_overshoot(part.density, problem.damping, stiffness)
    (pn, pb), (gn, gb) = _regions(problem, line, line_side, goal_line, goal_side)
    an, ab = _constraints(gn, gb, rel)
    bn, bb = _constraints(pn, pb, rel)
    # rows: n·g + t <= b (goal); (1 + r) n·g + t <= b + r n·c0 (overshoot); variables (gx, gy, t)
    a_ub = np.vstack([np.hstack([an, np.ones((len(an), 1))]), np.hstack([(1 + r) * bn, np.ones((len(bn), 1))])])
    b_ub = np.concatenate([ab, bb + r * (bn @ c0)])
    res = optimize.linprog([0.0, 0.0, -1.0], A_ub=a_ub, b_ub=b_ub,
                           bounds=[(None, None)] * 2 + [(None, problem.workspace.size)], method="highs")
    if res.status != 0 or res.x[2] < MIN_MARGIN_TOLERANCES * problem.tolerance.position:
        return None
    return SeparationGoal(np.asarray(res.x[:2], dtype=float), float(stiffness), float(res.x[2]), float(r))


def needs_separation(problem: AssemblyProblem) -> bool:
    """True unless each part starts wholly inside its own half plane of ``x = 0`` (the paper's assumption 1)."""
    for r in ROLES:
        poly = problem.part(r).polygon_world(problem.pose(r))
        if np.max(PAPER_LINE.depth(np.asarray(poly.exterior.coords), problem.side_of(r))) > 0.0:
            return True
    return False


def middle_line(problem: AssemblyProblem, hulls: dict, upper: Role) -> DividingLine | None:
    """The line ``y = c`` of a two-stage separation's second stage, with ``upper``'s hull above it and the other's
    below: ``c`` halfway along the range that leaves each hull's height room on its side; None when the heights
    add up to more than the workspace's (the parts' angles do not change in a separation)."""
    h = problem.workspace.height / 2
    heights = {r: float(np.ptp(np.asarray(hulls[r].exterior.coords)[:, 1])) for r in ROLES}
    lower = Role.INSERTED if upper is Role.INSERTING else Role.INSERTING
    low, high = -h + heights[lower], h - heights[upper]
    if low >= high:
        return None
    return DividingLine(0.5 * math.pi, 0.5 * (low + high))


@dataclass(frozen=True)
class _Move:
    """One planned separation stage: its line, where each part is on it, and each part's goal."""

    rank: int
    count: int
    line: DividingLine
    margin: float
    line_sides: dict
    goals: dict


class SeparationPlanner(StagePlanner):
    """The separation stage (the paper's part separation, section 5): nothing when the parts start one per half
    plane; otherwise radial fields confined to the two half planes of the separating line of largest margin
    move each part into its own half plane of ``x = 0`` (module docstring). Where no line does in one stage (P1
    starts on P2's side of it, side by side), two: the first puts one part above a line ``y = c`` and the other below
    (:func:`middle_line`), the second, on that line, moves each across ``x = 0`` into its own half plane."""

    def plan(self, state: PlanningState) -> None:
        problem = state.problem
        if not needs_separation(problem):
            return
        starts = {r: problem.part(r).centroid_world(problem.pose(r)) for r in ROLES}
        hulls = start_hulls(problem, state.angle)
        lines = separating_lines(hulls[Role.INSERTING], hulls[Role.INSERTED])
        if not lines:
            area = hulls[Role.INSERTING].intersection(hulls[Role.INSERTED]).area
            polygons = {r: problem.part(r).polygon_world(problem.part(r).pose_from_centroid(starts[r], state.angle[r]))
                        for r in ROLES}
            slide = plan_extraction(problem, polygons)
            if slide is None:
                state.check("separation (extraction)", False,
                            f"the parts' convex hulls meet at the start (overlap area {area:.4g}) and no slide of either "
                            "part clears them inside the workspace",
                            failure="separation: the parts' convex hulls meet at the start (interlocked or touching "
                                    "parts), no dividing line separates them, and no slide of either part out of the "
                                    "other clears them inside the workspace")
                return
            stage, starts = extraction_stage(state, slide, starts, self)
            state.check("separation (extraction)", True,
                        f"the convex hulls meet (overlap area {area:.4g}): the {slide.mover} part slides "
                        f"{slide.distance:.4g} along ({slide.direction[0]:.4f}, {slide.direction[1]:.4f}) in a corridor "
                        f"that keeps {slide.corridor.clearance:.3g} from the other part, which no field moves")
            state.add_stage(stage)
            hulls = {r: affinity.translate(hulls[r], *(starts[r] - stage_start)) for r, stage_start in
                     ((r, problem.part(r).centroid_world(problem.pose(r))) for r in ROLES)}
            lines = separating_lines(hulls[Role.INSERTING], hulls[Role.INSERTED])
        across = {r: (PAPER_LINE, state.side(r)) for r in ROLES}
        one = self._first(state, starts, hulls, lines, across)
        if one is not None:
            self._add_stage(state, "separation", starts, one)
            return
        for upper in ROLES:
            lower = Role.INSERTED if upper is Role.INSERTING else Role.INSERTING
            middle_at = middle_line(problem, hulls, upper)
            first = None if middle_at is None else self._first(
                state, starts, hulls, lines, {upper: (middle_at, Side.RIGHT), lower: (middle_at, Side.LEFT)})
            if first is None:
                continue
            middle = {r: first.goals[r].center for r in ROLES}
            moved = {r: affinity.translate(hulls[r], *(middle[r] - starts[r])) for r in ROLES}
            sides = {upper: Side.RIGHT, lower: Side.LEFT}
            goals = self._goals(state, middle, moved, middle_at, sides, across)
            if goals is not None:
                self._add_stage(state, "separation", starts, first)
                self._add_stage(state, "separation (across)", middle, _Move(1, 1, middle_at, 0.0, sides, goals))
                return
        state.check("separation (dividing line)", False,
                    f"none of {len(lines)} separating lines leaves room to move each part into its own half plane, "
                    "in one stage or in two",
                    failure=f"separation: none of {len(lines)} separating lines leaves room in the workspace to move "
                            "each part into its own half plane of x = 0")

    def _first(self, state: PlanningState, starts: dict, hulls: dict, lines: list, targets: dict) -> _Move | None:
        """The first line (by margin) with a goal for both parts in their ``targets`` (role -> (line, side))."""
        line_sides = {Role.INSERTING: Side.LEFT, Role.INSERTED: Side.RIGHT}
        for rank, (line, margin) in enumerate(lines, start=1):
            goals = self._goals(state, starts, hulls, line, line_sides, targets)
            if goals is not None:
                return _Move(rank, len(lines), line, margin, line_sides, goals)
        return None

    @staticmethod
    def _goals(state: PlanningState, starts: dict, hulls: dict, line: DividingLine, line_sides: dict,
               targets: dict) -> dict | None:
        """Each part's goal on ``line``: at the paper's stiffness, else at the critically damped one (no overshoot)."""
        problem = state.problem
        k = problem.damping
        goals = {}
        for r in ROLES:
            rho = problem.part(r).density
            for stiffness in (state.settings.radial_stiffness, k * k / (4.0 * rho)):
                goal = goal_point(problem, r, starts[r], hulls[r], line, line_sides[r], *targets[r], stiffness)
                if goal is not None:
                    break
            if goal is None:
                return None
            goals[r] = goal
        return goals

    def _add_stage(self, state: PlanningState, name: str, starts: dict, move: _Move) -> None:
        problem = state.problem
        tol = state.settings.settle_fraction * problem.tolerance.position
        durations, ends = [], {}
        for r in ROLES:
            part = problem.part(r)
            distance = float(np.hypot(*(starts[r] - move.goals[r].center)))
            durations.append(cf.centering_settle_time(max(distance, tol), tol, part.density, problem.damping,
                                                      move.goals[r].stiffness))
            ends[r] = part.pose_from_centroid(move.goals[r].center, state.angle[r])
        line = move.line
        state.check(f"{name} (dividing line)", True,
                    f"line {move.rank} of {move.count} by margin: angle {line.angle:.4f} rad, offset {line.offset:.4g}"
                    f"{f', margin {move.margin:.4g} to each hull' if move.margin else ''}; the {Role.INSERTING} part "
                    f"in its {move.line_sides[Role.INSERTING]} half plane")
        for r in ROLES:
            g = move.goals[r]
            state.check(f"{name} room ({r})", True,
                        f"radial field about ({g.center[0]:.4g}, {g.center[1]:.4g}), beta_r {g.stiffness:.6g}, "
                        f"overshoot ratio {g.overshoot:.4f}: the part stays {g.margin:.4g} inside the workspace and its "
                        f"half plane of the line at its goal and its overshoot")
        stage = StagePlan(
            name, StageKind.SEPARATION,
            {move.line_sides[r]: RadialKind(move.goals[r].stiffness, tuple(move.goals[r].center)) for r in ROLES},
            {f"beta_s{r.key}": move.goals[r].stiffness for r in ROLES}, "constant", float(max(durations)), ends,
            {r: PartMotion(move.line_sides[r]) for r in ROLES}, line, self)
        state.add_stage(stage)
        state.line = PAPER_LINE
