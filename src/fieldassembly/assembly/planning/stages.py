"""The stage planners: each plans one kind of stage, with its own checks and repairs.

Conventions: ``docs/conventions.md``. A strategy (:mod:`fieldassembly.assembly.planning.strategy`) runs its
stage planners in order on one :class:`PlanningState`: what the planner believes about the parts
(their sensed angles, their centroids once centered, the radial stiffness chosen), the stages
planned so far, and the checks and failures. A stage planner reads the state, appends its stages,
checks and failures, and updates the believed poses to the stage's predicted end. Planning a later
stage from a *sensed* state (closed-loop correction) is the same call on a state built from the
sensed poses.

The paper's stages (sections 1.3 and 3):

1. **Centering** (:class:`CenteringPlanner`). A radial field per half plane (eq. 6) with stiffness
   ``beta_r`` moves each part's centroid to its half plane's origin (eqs. 8–9, corrected in
   NOTES.md). Check: the worst start allowed in the half plane must not overshoot out of it; repair:
   lower the stiffness (a higher damping ratio ``k / (2 sqrt(rho beta_r))``).
2. **Rotation** (:class:`RotationPlanner`). A dynamic curl per half plane (eq. 11) turns each part
   by the shortest signed turn from its sensed angle to its assembly angle, ``beta = theta k / G``
   (eq. 15). The radial field stays on as a hold: it exerts no torque (eq. 10), so it leaves the
   turn unchanged, and it damps the drift a residual centering offset would cause (NOTES.md).
3. **Push** (:class:`PushPlanner`). One horizontal push for a symmetric pair, or a vertical then a
   horizontal push for an asymmetric pair (eqs. 16–17), each ``gamma = d k / G``, active only in the
   inserting part's half plane. The inserted part is held by its radial field during the vertical
   push; its half plane is switched off during the horizontal push, which P1 enters coasting.
   Checks: the active push phase (P1 wholly in its half plane while the push is on; NOTES.md: d1/d
   depends on ``a = k tau / rho``, and the paper's d2/d > 1/2 fails for k/rho > 0.613; repair: lower
   the push's tau), the approach path (the swept area must clear P2; no repair), the vertical push
   staying in the half plane. Where the assembly pose is a seat and the problem has a contact model,
   the final push is the seating push of :mod:`fieldassembly.assembly.planning.seating` (push short of the
   seat by the gain-error budget, then a radial dock confined to P1's corridor presses P1 home;
   check "seating push"), and the vertical push of an asymmetric pair ends in an alignment hold (a
   radial field at the raised position; check "alignment hold"). ``docs/contact.md`` has the design.

:class:`WorkspaceCheck` plans no stage: it checks that each part can turn in its half plane and that
the assembled parts lie inside the workspace.

The per-part designs (:func:`design_centering`, :func:`design_rotation`, :func:`design_push`) are
the closed-form pieces every stage planner is built from; studies that apply the sequence to a
single part (the friction study) use them too.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy import optimize

from fieldassembly.assembly.planning.plan import (
    AssemblyPlan,
    FieldKind,
    HalfPlaneField,
    PlanCheck,
    PlannerSettings,
    StageKind,
    StagePlan,
)
from fieldassembly.assembly.planning.seating import CORRIDOR_PAD, corridor_clearance, design_seating, is_seat
from fieldassembly.assembly.problem import ROLES, SIDES, AssemblyProblem, Role, Side, allowed_centroids, worst_offset
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import extents, swept_translation
from fieldassembly.geometry.pose import Pose, wrap_angle
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.base import Field
from fieldassembly.physics.fields.profiles import FadeOut

__all__ = [
    "PartStage",
    "design_centering",
    "design_rotation",
    "design_push",
    "PlanningState",
    "StagePlanner",
    "WorkspaceCheck",
    "CenteringPlanner",
    "RotationPlanner",
    "PushPlanner",
    "GEOMETRY_RTOL",
]

GEOMETRY_RTOL = 1e-9
"""Slack of geometric containment tests, relative to the workspace size (scale-free checks)."""


# ----------------------------------------------------------------------------------------------
# Per-part designs: the closed-form pieces
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PartStage:
    """One part's field in a stage, designed in closed form.

    Attributes
    ----------
    field : Field
        The field, unconfined (a stage planner confines it to the part's half plane).
    magnitude : float
        beta_r (centering), beta (rotation) or gamma (push).
    duration : float
        Time for the stage's closed-form residual to fall below the tolerance it was designed for.
    """

    field: Field
    magnitude: float
    duration: float


def design_centering(part: Part, offset: float, tolerance: float, damping: float, stiffness: float,
                     center=(0.0, 0.0)) -> PartStage:
    """A radial field of stiffness ``stiffness`` about ``center``, and how long it takes from ``offset``.

    The duration is the settle time of ``rho x'' + k x' + beta_r x = 0`` from rest at ``offset`` to
    ``tolerance`` (eqs. 8–9, corrected in NOTES.md; every damping regime).
    """
    duration = cf.centering_settle_time(offset, tolerance, part.density, damping, stiffness)
    return PartStage(Radial(stiffness, tuple(center)), float(stiffness), float(duration))


def design_rotation(part: Part, turn: float, tolerance: float, damping: float, profile: FadeOut,
                    center=(0.0, 0.0)) -> PartStage:
    """The curl that turns a centered part by ``turn`` radians (eq. 15 inverted), and its settle time."""
    beta = cf.curl_beta_for_angle(turn, damping, profile)
    duration = cf.first_order_settle_time(beta, part.density, damping, profile, tolerance)
    return PartStage(Curl(beta, tuple(center), profile=profile), float(beta), float(duration))


def design_push(part: Part, displacement, tolerance: float, damping: float, profile: FadeOut) -> PartStage:
    """The push that slides a part by ``displacement`` (eq. 17 inverted), and its settle time."""
    d = np.asarray(displacement, dtype=float).reshape(2)
    distance = float(np.hypot(*d))
    gamma = cf.push_gamma_for_distance(distance, damping, profile)
    duration = cf.first_order_settle_time(gamma, part.density, damping, profile, tolerance)
    return PartStage(Push(gamma, math.atan2(d[1], d[0]), profile=profile), float(gamma), float(duration))


# ----------------------------------------------------------------------------------------------
# The planning state
# ----------------------------------------------------------------------------------------------


@dataclass(eq=False)
class PlanningState:
    """What the planner knows and has planned so far.

    Attributes
    ----------
    problem : AssemblyProblem
    settings : PlannerSettings
    angle : dict
        ``{Role: float}``: the believed (sensed) angle of each part's frame.
    centroid : dict
        ``{Role: (2,) array or None}``: the believed centroid, None while only the half plane is known.
    stiffness : dict
        ``{Role: float}``: the radial stiffness chosen for each half plane (set by centering).
    stages, checks, failures : lists
        What has been planned, checked, and found to make the plan fail.
    symmetric : bool or None
        Whether P1's assembly position lies on the x-axis through its start (set by the push planner).
    """

    problem: AssemblyProblem
    settings: PlannerSettings
    angle: dict
    centroid: dict
    stiffness: dict
    stages: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    symmetric: bool | None = None

    @classmethod
    def start(cls, problem: AssemblyProblem, settings: PlannerSettings) -> "PlanningState":
        """The state before any stage: sensed angles, unknown positions, the starting stiffness."""
        return cls(problem, settings, {r: problem.sensed_theta(r) for r in ROLES}, {r: None for r in ROLES},
                   {r: settings.radial_stiffness for r in ROLES})

    # -- facts every planner uses ------------------------------------------------------------

    def side(self, role: Role):
        return self.problem.side_of(role)

    def origin(self, role: Role) -> np.ndarray:
        return self.problem.workspace.origin(self.side(role))

    def density(self, role: Role) -> float:
        return self.problem.part(role).density

    @property
    def damping(self) -> float:
        return self.problem.damping

    def pose(self, role: Role) -> Pose:
        """The believed pose of a part's frame (its centroid must be known)."""
        c = self.centroid[role]
        if c is None:
            raise ValueError(f"the {role} part's position is not known before centering")
        return self.problem.part(role).pose_from_centroid(c, self.angle[role])

    def poses(self) -> dict:
        return {r: self.pose(r) for r in ROLES}

    def inserted_target(self) -> Pose:
        """P2's assembled pose: centered in its half plane at the assembly angle."""
        return self.problem.target_poses()[Role.INSERTED]

    def inserting_target(self) -> Pose:
        """P1's assembled pose relative to where P2 is believed to be (its target until P2 is known)."""
        p2 = self.inserted_target() if self.centroid[Role.INSERTED] is None else self.pose(Role.INSERTED)
        return self.problem.assembly.inserting_target(p2)

    def target_angle(self, role: Role) -> float:
        if role is Role.INSERTED:
            return self.inserted_target().theta
        return self.inserting_target().theta

    def region(self, role: Role):
        return self.problem.workspace.region(self.side(role))

    # -- recording ---------------------------------------------------------------------------

    def check(self, name: str, passed: bool, detail: str, adjusted: bool = False,
              failure: str | None = None) -> None:
        """Record a check; a failed one adds ``failure`` (or its detail) to the plan's failures."""
        self.checks.append(PlanCheck(name, passed, detail, adjusted))
        if not passed:
            self.failures.append(failure or f"{name}: {detail}")

    def add_stage(self, stage: StagePlan) -> None:
        for half in SIDES:
            stage.fields.setdefault(half, HalfPlaneField.build(FieldKind.NONE, {},
                                                               self.problem.workspace.region(half)))
        self.stages.append(stage)

    def result(self, strategy: str) -> AssemblyPlan:
        return AssemblyPlan(
            stages=tuple(self.stages),
            feasible=not self.failures,
            reason="; ".join(self.failures) if self.failures else None,
            checks=tuple(self.checks),
            inserting_side=self.side(Role.INSERTING),
            symmetric=bool(self.symmetric),
            targets=self.problem.target_poses(),
            damping=self.damping,
            settings=self.settings,
            strategy=strategy,
        )


class StagePlanner(ABC):
    """Plans one kind of stage: appends its stages, checks and failures to the state."""

    @abstractmethod
    def plan(self, state: PlanningState) -> None:
        """Plan from ``state`` and update it to the stage's predicted end."""


# ----------------------------------------------------------------------------------------------
# The paper's stage planners
# ----------------------------------------------------------------------------------------------


class WorkspaceCheck(StagePlanner):
    """No stage: each part must turn inside its half plane, the assembled parts inside the workspace."""

    def plan(self, state: PlanningState) -> None:
        ws = state.problem.workspace
        for r in ROLES:
            part = state.problem.part(r)
            room = ws.turning_room(state.side(r))
            ok = part.radius <= room
            state.check(f"workspace ({r} part turns in its half plane)", ok,
                        f"part radius {part.radius:.4g} vs room {room:.4g} around the {state.side(r)} origin",
                        failure=f"the {r} part (radius {part.radius:.4g}) cannot turn inside its half plane "
                                f"(room {room:.4g})")
        region = ws.polygon().buffer(GEOMETRY_RTOL * ws.size)
        targets = state.problem.target_poses()
        inside = all(region.contains(state.problem.part(r).polygon_world(targets[r])) for r in ROLES)
        state.check("workspace (targets inside)", inside,
                    "assembled parts lie inside the workspace" if inside else
                    "an assembled part extends outside the workspace",
                    failure="the assembled parts do not lie inside the workspace")


def _overshoot_excess(part: Part, theta: float, bounds, origin, density, damping, stiffness):
    """Worst-case overshoot: the reflected start, shrunk by the overshoot ratio, must stay allowed."""
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, bounds)
    if not (xmin <= origin[0] <= xmax and ymin <= origin[1] <= ymax):
        return False, math.inf, "the part does not fit in its half plane at its sensed angle"
    ratio = cf.centering_overshoot(density, damping, stiffness)
    worst = -math.inf
    for cx in (xmin, xmax):
        for cy in (ymin, ymax):
            p = origin - ratio * (np.array([cx, cy]) - origin)
            worst = max(worst, xmin - p[0], p[0] - xmax, ymin - p[1], p[1] - ymax)
    return worst <= 0.0, worst, f"overshoot ratio {ratio:.4f}"


class CenteringPlanner(StagePlanner):
    """Stage 1: radial fields center both parts; the overshoot check lowers the stiffness if needed."""

    def plan(self, state: PlanningState) -> None:
        problem, settings, k = state.problem, state.settings, state.damping
        ws = problem.workspace
        for r in ROLES:
            part, side, origin, rho = problem.part(r), state.side(r), state.origin(r), state.density(r)
            theta = state.angle[r]
            bounds = ws.half_bounds(side)
            beta_r = state.stiffness[r]
            ok, worst, detail = _overshoot_excess(part, theta, bounds, origin, rho, k, beta_r)
            adjusted = False
            if not ok and math.isfinite(worst) and settings.adjust:
                # the overshoot ratio falls monotonically with beta_r and vanishes at critical damping,
                # where the excess is minus the origin's distance to the allowed box: bracket and solve
                def excess(b: float) -> float:
                    return _overshoot_excess(part, theta, bounds, origin, rho, k, b)[1]

                floor = min(k * k / (4 * rho), beta_r)
                if floor > 0 and excess(floor) < 0:
                    beta_new = optimize.brentq(excess, floor, beta_r, xtol=1e-14, rtol=1e-12, maxiter=2000) * (1 - 1e-6)
                    detail = (f"radial stiffness lowered {beta_r:.6g} -> {beta_new:.6g} so the worst-case "
                              f"overshoot stays in the {side} half plane "
                              f"({_overshoot_excess(part, theta, bounds, origin, rho, k, beta_new)[2]})")
                    beta_r, ok, adjusted = beta_new, True, True
            if ok and not adjusted:
                detail = f"worst-case overshoot stays in the {side} half plane ({detail}, beta_r {beta_r:.6g})"
            elif not ok:
                detail = f"worst-case overshoot leaves the {side} half plane by {worst:.4g} ({detail})"
            state.check(f"centering overshoot ({r})", ok, detail, adjusted,
                        failure=f"centering overshoot: the {r} part can overshoot out of its half plane by "
                                f"{worst:.4g}")
            state.stiffness[r] = beta_r
        settle_tol = settings.settle_fraction * problem.tolerance.position
        designs = {r: design_centering(problem.part(r), worst_offset(problem.part(r), state.angle[r],
                                                                     ws.half_bounds(state.side(r)), state.origin(r)),
                                       settle_tol, k, state.stiffness[r], state.origin(r)) for r in ROLES}
        for r in ROLES:
            state.centroid[r] = state.origin(r)
        state.add_stage(StagePlan(
            "centering", StageKind.CENTERING,
            {state.side(r): HalfPlaneField.build(FieldKind.RADIAL, {"beta_r": state.stiffness[r],
                                                                    "center": state.origin(r).tolist()},
                                                 state.region(r)) for r in ROLES},
            {f"beta_r{r.key}": state.stiffness[r] for r in ROLES},
            "constant",
            max(d.duration for d in designs.values()),
            state.poses(),
        ))


class RotationPlanner(StagePlanner):
    """Stage 2: a curl per half plane turns each centered part to its assembly angle (eq. 15)."""

    def plan(self, state: PlanningState) -> None:
        settings, k = state.settings, state.damping
        profile = FadeOut(tau=settings.rotation_tau)
        tol = settings.settle_fraction * state.problem.tolerance.orientation
        fields, magnitudes, durations = {state.side(r): None for r in ROLES}, {}, []
        # P2 first: P1's assembly angle is relative to where P2 ends up
        for r in (Role.INSERTED, Role.INSERTING):
            target = state.target_angle(r)
            turn = wrap_angle(target - state.angle[r])
            center = state.centroid[r]
            design = design_rotation(state.problem.part(r), turn, tol, k, profile, center)
            params = {"beta": design.magnitude, "turn": turn, "tau": settings.rotation_tau,
                      "center": np.asarray(center).tolist()}
            if settings.hold_during_rotation:
                fields[state.side(r)] = HalfPlaneField.build(FieldKind.CURL_HOLD,
                                                             params | {"beta_r": state.stiffness[r]}, state.region(r))
            else:
                fields[state.side(r)] = HalfPlaneField.build(FieldKind.CURL, params, state.region(r))
            magnitudes[f"beta_{r.key}"] = design.magnitude
            durations.append(design.duration)
            state.angle[r] = target
        state.add_stage(StagePlan("rotation", StageKind.ROTATION, fields,
                                  {key: magnitudes[key] for key in sorted(magnitudes)},
                                  f"FadeOut(tau={settings.rotation_tau:g})", max(durations), state.poses()))


class PushPlanner(StagePlanner):
    """Stage 3: one or two pushes slide P1 to its assembly pose relative to P2 (eq. 17)."""

    def plan(self, state: PlanningState) -> None:
        problem, settings, k = state.problem, state.settings, state.damping
        ws, tol = problem.workspace, problem.tolerance
        p1 = problem.inserting
        s1, s2 = state.side(Role.INSERTING), state.side(Role.INSERTED)
        theta1 = state.angle[Role.INSERTING]
        c_start = np.asarray(state.centroid[Role.INSERTING], dtype=float)
        target = state.inserting_target()
        c_goal = p1.centroid_world(target)
        dy = float(c_goal[1] - c_start[1])
        dx = float(c_goal[0] - c_start[0])
        state.symmetric = abs(dy) <= 1e-12 * ws.height
        push_tol = settings.settle_fraction * tol.position
        rho1 = state.density(Role.INSERTING)
        # the seat: where the assembly is a contact configuration, a dock finishes a shorter push
        p2_pose = state.inserted_target() if state.centroid[Role.INSERTED] is None else state.pose(Role.INSERTED)
        p2_target = problem.inserted.polygon_world(p2_pose)
        direction = (math.copysign(1.0, dx), 0.0)
        seated = problem.contact is not None and is_seat(p1.polygon_world(target), p2_target, direction,
                                                         problem.length_scale)
        budget = settings.seating_budget
        if not state.symmetric:
            self._vertical(state, c_start, dy, push_tol, budget if seated else None)
            c_start = np.asarray(state.centroid[Role.INSERTING], dtype=float)
        start_poly = p1.polygon_world(p1.pose_from_centroid(c_start, theta1))
        seat_distance = abs(dx)

        # active-phase condition: P1 wholly in its half plane while the horizontal push is on
        dxmin, dxmax, _, _ = extents(p1, theta1)
        lead = -(c_start[0] + dxmax) if s1 is Side.LEFT else (c_start[0] + dxmin)
        margin = tol.position
        distance = seat_distance / (1.0 + 2.0 * budget) if seated else seat_distance
        toward_line = (dx > 0) == (s1 is Side.LEFT)
        tau = settings.push_tau

        def active_distance(tau_: float) -> float:
            return cf.active_phase_fraction(rho1, k, tau_) * distance

        ok = active_distance(tau) <= lead - margin
        adjusted = False
        detail = (f"d1 = {active_distance(tau):.4g} of d = {distance:.4g} (d1/d = "
                  f"{cf.active_phase_fraction(rho1, k, tau):.4f} at k/rho = {k / rho1:.4g}, "
                  f"tau = {tau:.4g}); the leading edge is {lead:.4g} from the dividing line")
        # the smallest time scale tried: a = k tau / rho of 1e-3, where d1/d is about 1e-3 (NOTES.md)
        tau_floor = 1e-3 * rho1 / k
        room = 0.9 * (lead - margin)
        if not ok and settings.adjust and lead - margin > 0 and tau_floor < tau and active_distance(tau_floor) < room:
            tau_new = optimize.brentq(lambda t_: active_distance(t_) - room, tau_floor, tau, xtol=1e-12 * tau)
            detail = (f"push time scale lowered tau {tau:.4g} -> {tau_new:.4g}: d1 = {active_distance(tau_new):.4g} "
                      f"<= {lead - margin:.4g} (was {active_distance(tau):.4g}; d1/d "
                      f"{cf.active_phase_fraction(rho1, k, tau):.4f} -> "
                      f"{cf.active_phase_fraction(rho1, k, tau_new):.4f})")
            tau, ok, adjusted = tau_new, True, True
        state.check("active push phase", ok, detail, adjusted,
                    failure=f"active push phase: the inserting part would leave its half plane while the push "
                            f"is on (d1 = {active_distance(tau):.4g} > {lead - margin:.4g})")

        # approach path: the swept area must clear P2 until the final contact
        blocked = swept_translation(start_poly, (dx, 0.0)).intersection(p2_target).area
        threshold = tol.overlap * min(p1.area, problem.inserted.area)
        clear = blocked <= threshold and toward_line
        state.check("approach path", clear,
                    f"swept area meets the inserted part in {blocked:.3g} (threshold {threshold:.3g})"
                    + ("" if toward_line else "; the target is not across the dividing line"),
                    failure="approach path: the horizontal push's swept area runs into the inserted part"
                    if toward_line else "approach path: the assembly position is not on the far side of the "
                                        "dividing line from the inserting part")
        profile = FadeOut(tau=tau)
        design = design_push(p1, (math.copysign(distance, dx), 0.0), push_tol, k, profile)
        push = {"gamma": design.magnitude, "angle": 0.0 if dx >= 0 else math.pi, "distance": distance, "tau": tau}
        magnitudes = {"gamma_x": design.magnitude}
        if seated:
            pad = max(CORRIDOR_PAD * p1.radius, 2.0 * budget * abs(dy))
            clearance = corridor_clearance(p1, problem.inserted)
            seat = design_seating(p1, start_poly, p2_target, c_start, c_goal, direction, budget, 0.5 * tol.position,
                                  pad, clearance, k, tau)
            dock = {"beta_dock": seat.dock_beta, "dock_center": seat.dock_center.tolist(),
                    "dock_start": seat.dock_start, "corridor": [ring.tolist() for ring in seat.corridor],
                    "pad": pad, "clearance": clearance}
            corridor = shapely.union_all([shapely.Polygon(r) for r in seat.corridor])
            near_p2 = p2_target.buffer(clearance, join_style="mitre", mitre_limit=10.0)
            outside = start_poly.difference(corridor).area + \
                p1.polygon_world(target).difference(corridor).difference(near_p2).area
            state.check("seating push", outside <= threshold,
                        f"the assembly is a contact configuration: the push is planned for {distance:.4g} of the "
                        f"{seat_distance:.4g} to the seat (gains up to {1 + budget:.3g} stop {seat.standoff:.3g} "
                        f"short); from t = {seat.dock_start:.4g} a dock (beta_d = {seat.dock_beta:.4g}, "
                        f"critically damped at gain {1 + budget:.3g}) in P1's corridor presses it home with "
                        f"{seat.press_force:.3g}, centred {seat.press_depth:.3g} past the seat; P1 arrives at "
                        f"speed {seat.arrival_speed:.3g}, and P2 is pressed away by about {seat.press_depth:.3g}",
                        failure=f"seating push: the dock's corridor leaves {outside:.3g} of the inserting part "
                                f"outside at the start or at the seat, away from the inserted part "
                                f"(threshold {threshold:.3g})")
            fields = {s1: HalfPlaneField.build(FieldKind.PUSH_DOCK, {**push, **dock}, state.region(Role.INSERTING)),
                      s2: HalfPlaneField.build(FieldKind.DOCK, dock, state.region(Role.INSERTED))}
            magnitudes["beta_dock"] = seat.dock_beta
            profile_text = f"FadeOut(tau={tau:.6g}); dock from t = {seat.dock_start:.6g}"
            duration = seat.duration
        else:
            fields = {s1: HalfPlaneField.build(FieldKind.PUSH, push, state.region(Role.INSERTING)),
                      s2: HalfPlaneField.build(FieldKind.NONE, {}, state.region(Role.INSERTED))}
            profile_text = f"FadeOut(tau={tau:.6g})"
            duration = design.duration
        state.centroid[Role.INSERTING] = c_goal
        state.add_stage(StagePlan(
            "horizontal push", StageKind.HORIZONTAL_PUSH, fields, magnitudes, profile_text, duration,
            {Role.INSERTING: target, Role.INSERTED: state.pose(Role.INSERTED)},
            crossing_after=tau * math.pi / 2,
        ))

    @staticmethod
    def _vertical(state: PlanningState, c_start: np.ndarray, dy: float, push_tol: float,
                  budget: float | None = None) -> None:
        """The vertical push of an asymmetric pair, with P2 held by its radial field.

        With a gain budget (a seated assembly) a radial hold (eq. 6) centred on P1's raised position
        switches on when the push's active phase ends: its equilibrium does not depend on the push's gain,
        so P1 starts the final push on its line, whatever the push gain; critically damped at the gain
        ``1 + budget`` (:mod:`fieldassembly.assembly.planning.seating`), the stage lasts until the worst gain in
        the budget has settled to the push tolerance.
        """
        problem, settings, k = state.problem, state.settings, state.damping
        p1 = problem.inserting
        theta1 = state.angle[Role.INSERTING]
        profile = FadeOut(tau=settings.push_tau)
        design = design_push(p1, (0.0, dy), push_tol, k, profile)
        push = {"gamma": design.magnitude, "angle": math.copysign(math.pi / 2, dy), "distance": abs(dy),
                "tau": settings.push_tau}
        kind, duration, magnitudes, profile_text = FieldKind.PUSH, design.duration, {"gamma_y": design.magnitude}, \
            f"FadeOut(tau={settings.push_tau:g})"
        if budget is not None:
            rho = p1.density
            beta = k * k / (4.0 * rho * (1.0 + budget))
            t_hold = profile.duration
            reach, speed = (float(v) for v in cf.fadeout_response(design.magnitude / rho, k / rho, profile.tau,
                                                                   t_hold))
            duration = t_hold + max(
                cf.centering_settle_time(g * reach - abs(dy), push_tol, rho, k, beta * h, g * speed)
                for g in (1.0 - budget, 1.0 + budget) for h in (1.0 - budget, 1.0 + budget))
            kind = FieldKind.PUSH_HOLD
            push.update({"beta_r": beta, "center": (c_start + np.array([0.0, dy])).tolist(), "hold_start": t_hold})
            magnitudes["beta_align"] = beta
            profile_text += f"; radial hold from t = {t_hold:.6g}"
        xmin, xmax, ymin, ymax = allowed_centroids(p1, theta1, problem.workspace.half_bounds(state.side(Role.INSERTING)))
        slack = 1e-12 * problem.workspace.height
        if budget is not None:
            # from the hold's start P1 is at most |g reach - |dy|| off the raised position, moving at g speed;
            # the hold pulls it back, so it strays at most a further g speed rho / k (the free coast)
            stray = max(abs(g * reach - abs(dy)) + g * speed * rho / k for g in (1.0 - budget, 1.0 + budget))
            raised = c_start[1] + dy
            state.check("alignment hold", ymin - slack <= raised - stray and raised + stray <= ymax + slack,
                        f"a radial hold (beta_r = {beta:.4g}) centred on the raised position from t = {t_hold:.4g} "
                        f"puts P1 on its line within {push_tol:.3g} for push and hold gains in "
                        f"[{1 - budget:.3g}, {1 + budget:.3g}]; P1 strays at most {stray:.3g} from it, within "
                        f"[{ymin:.6g}, {ymax:.6g}]",
                        failure="with the gain-error budget the vertical push could carry the inserting part out of "
                                "its half plane")
        ok = ymin - slack <= c_start[1] + dy <= ymax + slack
        state.check("workspace (vertical push stays in the half plane)", ok,
                    f"raised centroid y {c_start[1] + dy:.6g} within [{ymin:.6g}, {ymax:.6g}]",
                    failure="the vertical push would move the inserting part out of its half plane")
        state.centroid[Role.INSERTING] = c_start + np.array([0.0, dy])
        hold = HalfPlaneField.build(FieldKind.RADIAL_HOLD, {"beta_r": state.stiffness[Role.INSERTED],
                                                            "center": state.origin(Role.INSERTED).tolist()},
                                    state.region(Role.INSERTED))
        state.add_stage(StagePlan(
            "vertical push", StageKind.VERTICAL_PUSH,
            {state.side(Role.INSERTING): HalfPlaneField.build(kind, push, state.region(Role.INSERTING)),
             state.side(Role.INSERTED): hold},
            magnitudes, profile_text, duration, state.poses(),
        ))
