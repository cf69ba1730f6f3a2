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
   docs/notes.md). Check: the worst start allowed in the half plane must not overshoot out of it; repair:
   lower the stiffness (a higher damping ratio ``k / (2 sqrt(rho beta_r))``).
2. **Rotation** (:class:`RotationPlanner`). A dynamic curl per half plane (eq. 11) turns each part
   by the shortest signed turn from its sensed angle to its assembly angle, ``beta = theta k / G``
   (eq. 15). The radial field stays on as a hold: it exerts no torque (eq. 10), so it leaves the
   turn unchanged, and it damps the drift a residual centering offset would cause (docs/notes.md).
3. **Push** (:class:`~fieldassembly.assembly.planning.push.PushPlanner`). One horizontal push for a symmetric pair, or a vertical then a
   horizontal push for an asymmetric pair (eqs. 16–17), each ``gamma = d k / G``, active only in the
   inserting part's half plane. The inserted part is held by its radial field during the vertical
   push; its half plane is switched off during the horizontal push, which P1 enters coasting.
   Checks: the active push phase (P1 wholly in its half plane while the push is on; docs/notes.md: d1/d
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
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import optimize

from fieldassembly.assembly.planning.bounds import total_time_lower_bound
from fieldassembly.assembly.planning.kinds import CurlKind, RadialKind
from fieldassembly.assembly.planning.plan import (
    AssemblyPlan,
    PartMotion,
    PlanCheck,
    PlannerSettings,
    StageKind,
    StagePlan,
)
from fieldassembly.assembly.planning.policy import MIN_GAIN_MOTION_SIGMAS, THRESHOLD_SIGMAS
from fieldassembly.assembly.problem import (
    PAPER_LINE,
    ROLES,
    AssemblyProblem,
    DividingLine,
    Role,
    allowed_centroids,
    worst_offset,
)
from fieldassembly.errors import PlanningError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose, wrap_angle, wrap_angles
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
    ``tolerance`` (eqs. 8–9, corrected in docs/notes.md; every damping regime).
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
    sides : dict
        ``{Role: Side}``: the half plane of the stage's dividing line each part is in (set at the start from
        the problem's starting poses; a stage that moves a part across the line updates it).
    line : DividingLine
        The dividing line of the stages planned now.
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
    sides: dict = field(default_factory=dict)
    line: DividingLine = PAPER_LINE

    @classmethod
    def start(cls, problem: AssemblyProblem, settings: PlannerSettings) -> "PlanningState":
        """The state before any stage: sensed angles, unknown positions, the starting stiffness."""
        return cls(problem, settings, {r: problem.sensed_theta(r) for r in ROLES}, {r: None for r in ROLES},
                   {r: settings.radial_stiffness for r in ROLES}, sides={r: problem.side_of(r) for r in ROLES})

    # -- facts every planner uses ------------------------------------------------------------

    def side(self, role: Role):
        return self.sides[Role(role)]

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
            raise PlanningError(f"the {role} part's position is not known before centering")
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
        return self.line.region(self.side(role))

    # -- recording ---------------------------------------------------------------------------

    def check(self, name: str, passed: bool, detail: str, adjusted: bool = False,
              failure: str | None = None) -> None:
        """Record a check; a failed one adds ``failure`` (or its detail) to the plan's failures."""
        self.checks.append(PlanCheck(name, passed, detail, adjusted))
        if not passed:
            self.failures.append(failure or f"{name}: {detail}")

    def add_stage(self, stage: StagePlan) -> None:
        self.stages.append(stage)

    def part_motions(self, crossing: dict | None = None, models: dict | None = None) -> dict:
        """``{Role: PartMotion}`` of a stage planned now: each part in its half plane, ``crossing`` (role ->
        stage time) saying who may cross the dividing line and when, ``models`` (role -> kind) the closed-form
        model of a part that its half plane's kind does not describe."""
        crossing, models = crossing or {}, models or {}
        return {r: PartMotion(self.side(r), crossing.get(r), models.get(r)) for r in ROLES}

    def stage(self, name: str, kind: str, fields: dict, magnitudes: dict, profile: str, duration: float,
              predicted_end: dict, crossing: dict | None = None, models: dict | None = None,
              planner: "StagePlanner | None" = None, checkpoint: float | None = None) -> StagePlan:
        """A stage on this state's dividing line, with its parts where the state believes them."""
        return StagePlan(name, kind, fields, magnitudes, profile, duration, predicted_end,
                         self.part_motions(crossing, models), self.line, planner, checkpoint)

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
            bound=None if self.settings.max_force is None else
            total_time_lower_bound(self.problem, self.settings.max_force),
        )


class StagePlanner(ABC):
    """Plans one kind of stage: appends its stages, checks and failures to the state."""

    @abstractmethod
    def plan(self, state: PlanningState) -> None:
        """Plan from ``state`` and update it to the stage's predicted end."""

    def replan(self, stage: StagePlan, problem: AssemblyProblem, plan: AssemblyPlan, sensed: dict) -> StagePlan:
        """The stage as a batch of trials would have it, each planned from its own sensed angles.

        ``sensed`` maps each role to the (N,) sensed angles. The default: the stage does not depend on
        them (its duration and magnitudes are the plan's). The result's per-trial values are arrays.
        """
        return stage

    # -- the closed loop (fieldassembly.assembly.planning.policy) --------------------------------

    def prepare(self, stage: StagePlan, run) -> StagePlan | None:
        """A corrective stage to run before ``stage`` from the trials' sensed state (``run``, a ``PolicyRun``),
        or None when no trial needs one. The default: none."""
        return None

    def reaim(self, stage: StagePlan, run) -> StagePlan:
        """``stage`` re-planned from the trials' sensed state where it deviates beyond the thresholds; the
        other trials keep the plan's values exactly. The default: the stage as planned."""
        return stage

    def measure(self, stage: StagePlan, before: dict | None, run) -> None:
        """Update the policy's measured gains from the sensings before and after ``stage``. Default: nothing."""

    def correct(self, stage: StagePlan, run) -> StagePlan | None:
        """A corrective stage after ``stage`` from the trials' sensed state, or None when no trial needs one."""
        return None

    def checkpoint(self, stage: StagePlan, before: dict, run):
        """At ``stage.checkpoint``, from the trials' sensed state there (``run.sensed``) and before the stage
        (``before``): ``(cut, correction)``, the trials to stop there (a mask) and the stage they run instead of
        the rest, or None when no trial is cut. The default: none."""
        return None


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


def _capped_stiffness(state: PlanningState, role: Role, beta_r: float, offset: float) -> float:
    """The radial stiffness within the force bound: ``|f| = beta_r |p - o| <= beta_r (offset + R)``.

    The centroid of a centering part never lies farther from the field's centre than at its start (the
    oscillator's energy ``rho v^2 / 2 + beta_r x^2 / 2`` only falls), so ``offset + R`` (``R`` the part's radius
    about its centroid) bounds ``|p - o|`` over the whole stage. Records the check "force bound (centering, ...)".
    """
    force = state.settings.max_force
    if force is None:
        return beta_r
    reach = offset + state.problem.part(role).radius
    cap = force / reach
    capped = min(beta_r, cap)
    state.check(f"force bound (centering, {role})", True,
                f"beta_r {capped:.6g} x (worst offset {offset:.4g} + radius "
                f"{state.problem.part(role).radius:.4g}) <= max_force {force:.6g}"
                + (f" (lowered from {beta_r:.6g})" if capped < beta_r else ""), adjusted=capped < beta_r)
    return capped


def rotation_tau_for_force(state: PlanningState, turns: dict, holds: dict, reach: dict, tau: float) -> float:
    """The curls' time scale: at least ``tau``, and long enough that no curl asks for more than the force bound.

    A curl ``beta g rot90(r)`` with a radial hold ``-beta_r r`` (orthogonal to it) has ``|f| = |r| sqrt(beta^2 g^2 +
    beta_r^2) <= reach sqrt(beta^2 + beta_r^2)``; eq. 15 gives ``|beta| = |turn| k / (tau (pi/2 - 1))``, so the
    bound asks for ``tau >= |turn| k / ((pi/2 - 1) sqrt((F / reach)^2 - beta_r^2))``. ``turns``, ``holds`` (radial
    hold stiffness, 0 for none) and ``reach`` (the largest ``|r|`` on the part) map each role.
    """
    force = state.settings.max_force
    if force is None:
        return tau
    g_unit = math.pi / 2 - 1.0
    for r, turn in turns.items():
        room = (force / reach[r]) ** 2 - holds[r] ** 2
        if room <= 0.0:
            raise PlanningError(f"actuators.max_force: {force:.6g} leaves no force for the {r} part's curl over its "
                                f"radial hold (beta_r {holds[r]:.6g} at reach {reach[r]:.4g})")
        tau = max(tau, abs(float(turn)) * state.damping / (g_unit * math.sqrt(room)))
    return tau


class CenteringPlanner(StagePlanner):
    """Stage 1: radial fields center both parts; the overshoot check lowers the stiffness if needed."""

    def plan(self, state: PlanningState) -> None:
        problem, settings, k = state.problem, state.settings, state.damping
        ws = problem.workspace
        for r in ROLES:
            part, side, origin, rho = problem.part(r), state.side(r), state.origin(r), state.density(r)
            theta = state.angle[r]
            bounds = ws.half_bounds(side)
            beta_r = _capped_stiffness(state, r, state.stiffness[r], worst_offset(part, theta, bounds, origin))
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
        state.add_stage(state.stage(
            "centering", StageKind.CENTERING,
            {state.side(r): RadialKind(state.stiffness[r], state.origin(r)) for r in ROLES},
            {f"beta_r{r.key}": state.stiffness[r] for r in ROLES},
            "constant",
            max(d.duration for d in designs.values()),
            state.poses(),
            planner=self,
        ))


class RotationPlanner(StagePlanner):
    """Stage 2: a curl per half plane turns each centered part to its assembly angle (eq. 15)."""

    def plan(self, state: PlanningState) -> None:
        settings, k = state.settings, state.damping
        tol = settings.settle_fraction * state.problem.tolerance.orientation
        fields, magnitudes, durations = {state.side(r): None for r in ROLES}, {}, []
        # P2 first: P1's assembly angle is relative to where P2 ends up
        turns = {}
        for r in (Role.INSERTED, Role.INSERTING):
            target = state.target_angle(r)
            turns[r] = (target, wrap_angle(target - state.angle[r]))
            state.angle[r] = target
        holds = {r: state.stiffness[r] if settings.hold_during_rotation else 0.0 for r in ROLES}
        # a centered part is within the centering's settle tolerance of the curl's centre
        settled = settings.settle_fraction * state.problem.tolerance.position
        reach = {r: state.problem.part(r).radius + settled for r in ROLES}
        tau = rotation_tau_for_force(state, {r: turn for r, (_, turn) in turns.items()}, holds, reach,
                                     settings.rotation_tau)
        if tau != settings.rotation_tau:
            state.check("force bound (rotation)", True, f"curl time scale tau {settings.rotation_tau:g} -> {tau:.6g} "
                        f"so that |f| <= max_force {settings.max_force:.6g} on both parts", adjusted=True)
        profile = FadeOut(tau=tau)
        for r in (Role.INSERTED, Role.INSERTING):
            turn = turns[r][1]
            center = state.centroid[r]
            design = design_rotation(state.problem.part(r), turn, tol, k, profile, center)
            hold = state.stiffness[r] if settings.hold_during_rotation else None
            fields[state.side(r)] = CurlKind(design.magnitude, turn, tau, center, hold)
            magnitudes[f"beta_{r.key}"] = design.magnitude
            durations.append(design.duration)
        state.add_stage(state.stage("rotation", StageKind.ROTATION, fields,
                                  {key: magnitudes[key] for key in sorted(magnitudes)},
                                  f"FadeOut(tau={tau:g})", max(durations), state.poses(),
                                  # a closed loop senses when the curls are over: the turn so far against the
                                  # turn at the end measures the damping (RotationPlanner.measure)
                                  planner=self, checkpoint=profile.duration))

    def replan(self, stage: StagePlan, problem: AssemblyProblem, plan: AssemblyPlan, sensed: dict) -> StagePlan:
        """Each trial's curls from its sensed angles: ``beta = turn / eta`` (eq. 15 inverted with the plan's
        damping) for the shortest turn to the assembly angle, and the stage's settle time for the largest."""
        tol = plan.settings.settle_fraction * problem.tolerance.orientation
        settle = np.zeros(len(next(iter(sensed.values()))))
        fields = {}
        for role in ROLES:
            side = stage.side_of(role)
            kind = stage.fields[side]
            profile = FadeOut(tau=kind.tau)
            turn = wrap_angles(plan.targets[role].theta - sensed[role])
            planned = turn / cf.damping_reciprocal(plan.damping, profile)
            settle = np.maximum(settle, cf.first_order_settle_time(planned, problem.part(role).density, plan.damping,
                                                                   profile, tol))
            fields[side] = replace(kind, beta=planned, turn=turn)
        return stage.with_fields(fields, duration=settle)

    def reaim(self, stage: StagePlan, run) -> StagePlan:
        """The curls of the trials whose sensed angle (after the centering) differs from the one the rotation was
        planned from by more than the threshold, re-planned from the sensed angle (eq. 15 inverted)."""
        sensed = {r: run.sensed[r][:, 2] for r in ROLES}
        moved = np.zeros(run.n, dtype=bool)
        for r in ROLES:
            moved |= np.abs(wrap_angles(sensed[r] - run.believed_angle[r])) > run.thresholds.orientation
        if not moved.any():
            return stage
        fresh = self.replan(stage, run.problem, run.plan, sensed)
        fresh = fresh.with_fields({side: kind.perturbed(run.true_gains) for side, kind in fresh.fields.items()},
                                  duration=np.maximum(fresh.duration + run.jitter(stage), 0.1 * fresh.duration))
        return stage.blend(fresh, moved)

    def checkpoint(self, stage: StagePlan, before: dict | None, run):
        """At the end of the curls' active phase: the angles there and at the stage's start, kept for
        :meth:`measure`; no trial is cut."""
        run.midway["rotation"] = {r: (run.believed_angle[r] if before is None else before[r][:, 2]).copy()
                                  for r in ROLES}
        run.midway["rotation checkpoint"] = {r: run.sensed[r][:, 2].copy() for r in ROLES}
        return None

    def measure(self, stage: StagePlan, before: dict | None, run) -> None:
        """The curl gain of each half plane: the sensed turn over the commanded one (the largest turn so far); and
        after the plan's rotation the damping (:func:`_measure_damping`)."""
        sigma = run.settings.sensing.sigmas[1]
        started = run.midway.pop("rotation", None)
        midway = run.midway.pop("rotation checkpoint", None)
        if started is not None:
            _measure_damping(stage, started, midway, run)
        for r in ROLES:
            kind = stage.acting(r)
            if not isinstance(kind, CurlKind):
                continue
            commanded = np.asarray(kind.turn, dtype=float) * np.ones(run.n)
            start = started[r] if started is not None else run.believed_angle[r] if before is None else before[r][:, 2]
            turned = wrap_angles(run.sensed[r][:, 2] - start)
            usable = (np.abs(commanded) >= MIN_GAIN_MOTION_SIGMAS * sigma) & \
                (np.abs(commanded) > run.gain_weight["curl"][r]) & run.active
            safe = np.where(usable, commanded, 1.0)
            run.gain["curl"][r] = np.where(usable, turned / safe, run.gain["curl"][r])
            run.gain_weight["curl"][r] = np.where(usable, np.abs(commanded), run.gain_weight["curl"][r])

    def correct(self, stage: StagePlan, run) -> StagePlan | None:
        """Corrective curls for the parts whose sensed angle error is above the threshold, each turn divided by
        the measured curl gain, about the plan's centre with its radial hold (``stage`` is the plan's own,
        nominal rotation). None when no trial needs one."""
        profile = FadeOut(tau=run.plan.settings.rotation_tau)
        tol = run.plan.settings.settle_fraction * run.problem.tolerance.orientation
        k = run.problem.damping
        fields, duration, any_need = {}, np.zeros(run.n), False
        turned = None
        # P2 first: P1's assembly angle is relative to where P2 ends up
        for r in (Role.INSERTED, Role.INSERTING):
            error = run.sensed_angle_error(r, turned)
            # P2's own angle is not judged, only P1's relative to it (and P1 follows P2's estimate): turning P2 on a
            # sensing within the noise would trade a known error for a fresh one, so P2 is turned only beyond it
            # (and P1 before a seat down to the floor: PolicyRun.seated)
            threshold = run.thresholds.noise_orientation if r is Role.INSERTED else \
                run.thresholds.seat_orientation if run.seated else run.thresholds.orientation
            need = np.abs(error) > threshold
            turned = need if r is Role.INSERTED else turned
            any_need |= bool(need.any())
            turn = np.where(need, error / run.gain["curl"][r], 0.0)
            beta = turn / cf.damping_reciprocal(k, profile)
            settle = cf.first_order_settle_time(np.where(need, beta, 1.0), run.problem.part(r).density, k, profile,
                                                tol)
            duration = np.maximum(duration, np.where(need, settle, 0.0))
            side = stage.side_of(r)
            planned = stage.fields[side]    # this planner's own curl: its centre and radial hold
            fields[side] = CurlKind(beta, turn, profile.tau, planned.center, planned.hold_beta_r).perturbed(
                run.true_gains)
        if not any_need:
            return None
        return StagePlan(f"{stage.name} correction", StageKind.CORRECTION, fields,
                         {f"beta_{r.key}": fields[stage.side_of(r)].beta for r in ROLES}, stage.profile, duration,
                         {}, stage.parts, stage.line, self)


def _measure_damping(stage: StagePlan, started: dict, midway: dict, run) -> None:
    """The damping ``k`` of each trial's surface, from the turn of the plan's rotation at its checkpoint and at its end.

    A curl's turn obeys eq. 12 with ``a = k / rho`` whatever the part's shape (its torque, inertia and damping torque
    are all proportional to the polar moment): its gain scales the turn, the damping also shapes it in time. The turn
    at the end of the active phase over the whole turn (the estimate at the stage's end holds the turn still to
    come, :meth:`PolicyRun._sense`) is a function of ``k`` alone
    (:func:`~fieldassembly.physics.closed_form.fadeout_damping`), taken from the part that turned most by then. A push
    gain measured at a checkpoint does not see ``k`` where ``rho / k`` is long against the push's ``tau`` (the part
    moves on its inertia there, and coasts ``1 / k`` after), although the push's whole travel is ``1 / k``
    (eq. 17): the push planners turn the gains they measure into whole-travel gains with this ``k``. A measurement
    is kept where it stands out of its noise,
    ``|ln(k / k_plan)| > (THRESHOLD_SIGMAS sqrt(2) sigma + f) / (|turn| |S|)``, with ``|turn|`` the turn at the
    checkpoint, ``S = d ln(ratio) / d ln k``, ``sqrt(2) sigma`` the noise of the turn there (a single frame against the start's estimate) and ``f`` the floor of the orientation threshold, twice the
    plan's own residual (on the default example without sensing errors the exact engine's turns give ``k`` 5e-5 off).
    """
    sigma = run.settings.sensing.sigmas[1]
    best = np.zeros(run.n)
    ratio = np.ones(run.n)
    density = np.ones(run.n)
    for r in ROLES:
        if not isinstance(stage.acting(r), CurlKind):
            continue
        early = wrap_angles(midway[r] - started[r])
        late = wrap_angles(run.sensed[r][:, 2] - started[r])
        better = np.abs(early) > best
        ratio = np.where(better, late / np.where(early == 0.0, 1.0, early), ratio)
        density = np.where(better, run.problem.part(r).density, density)
        best = np.maximum(best, np.abs(early))
    k_plan = run.problem.damping
    usable = (best >= MIN_GAIN_MOTION_SIGMAS * sigma) & (ratio > 1.0) & run.active
    if not usable.any():
        return
    kind = next(stage.acting(r) for r in ROLES if isinstance(stage.acting(r), CurlKind))
    k = np.full(run.n, k_plan)
    slope = np.ones(run.n)
    for rho in np.unique(density[usable]):
        rows = usable & (density == rho)
        k[rows], slope[rows] = cf.fadeout_damping(ratio[rows], float(rho), float(kind.tau), float(stage.checkpoint),
                                                  math.inf, k_plan)
    # the turns also carry the plan's own residual, below the floor of the orientation threshold (seat_orientation)
    spread = THRESHOLD_SIGMAS * math.sqrt(2.0) * sigma + run.thresholds.seat_orientation
    noise = spread / (np.maximum(best, 1e-300) * np.maximum(np.abs(slope), 1e-12))
    keep = usable & (np.abs(np.log(k / k_plan)) > noise)
    run.damping = np.where(keep, k, run.damping)

