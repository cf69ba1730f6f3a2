"""The push stage planner: one or two pushes slide P1 to its assembly pose relative to P2 (eqs. 16–17).

Conventions: ``docs/conventions.md``. One horizontal push for a symmetric pair, or a vertical then a
horizontal push for an asymmetric pair, each ``gamma = d k / G``, active only in the inserting part's half
plane. The inserted part is held by its radial field during the vertical push; its half plane is switched
off during the horizontal push, which P1 enters coasting. Checks: the active push phase (P1 wholly in its
half plane while the push is on; docs/notes.md: d1/d depends on ``a = k tau / rho``; repair: lower the push's
tau), the approach path (the swept area must clear P2; no repair), the vertical push staying in the half
plane. Where the assembly pose is a seat and the problem has a contact model, the final push is the
seating push of :mod:`fieldassembly.assembly.planning.seating` (check "seating push"), and the vertical
push of an asymmetric pair ends in an alignment hold (check "alignment hold").
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely
from scipy import optimize

from fieldassembly.assembly.planning.kinds import (
    Corridor,
    CorridorKind,
    Dock,
    DockKind,
    HeldKind,
    NoField,
    PushKind,
    RadialHold,
    RadialKind,
)
from fieldassembly.assembly.planning.plan import PartMotion, StageKind, StagePlan
from fieldassembly.assembly.planning.policy import GAIN_RANGE, MIN_GAIN_MOTION_SIGMAS, THRESHOLD_SIGMAS
from fieldassembly.assembly.planning.seating import (
    CORRIDOR_PAD,
    backoff_distance,
    corridor_clearance,
    corridor_pieces,
    design_seating,
    is_seat,
)
from fieldassembly.assembly.planning.stages import PlanningState, StagePlanner, design_push
from fieldassembly.assembly.problem import ROLES, Role, Side, allowed_centroids
from fieldassembly.geometry.polygons import convex_decomposition, extents, swept_translation
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.hybrid import handover_margin

__all__ = ["PushPlanner", "approach_corridor", "CORRIDOR_REACH"]


def push_tau_for_force(state: PlanningState, distance: float) -> float:
    """The shortest push time scale the force bound allows for ``distance``: ``gamma = d k / (tau (pi/2 - 1))`` (eq.
    17 inverted) and ``|f| = gamma g <= gamma``, so ``tau >= d k / ((pi/2 - 1) F)``; 0 without a bound."""
    force = state.settings.max_force
    if force is None:
        return 0.0
    return abs(float(distance)) * state.damping / ((math.pi / 2 - 1.0) * force)


def check_hold_force(state: PlanningState, name: str, beta: float, reach: float) -> None:
    """Record the force bound of a radial hold or dock ``beta`` on a part whose points lie within ``reach`` of its
    centre: ``|f| <= beta reach`` must be at most ``actuators.max_force`` (no repair: the stiffness is fixed by the
    damping, :mod:`fieldassembly.assembly.planning.seating`)."""
    force = state.settings.max_force
    if force is None:
        return
    peak = beta * reach
    state.check(f"force bound ({name})", peak <= force,
                f"beta {beta:.4g} x reach {reach:.4g} = {peak:.4g} vs max_force {force:.6g}",
                failure=f"force bound ({name}): the field asks for {peak:.4g} > max_force {force:.6g}")


class PushPlanner(StagePlanner):
    """Stage 3: one or two pushes slide P1 to its assembly pose relative to P2 (eq. 17).

    Parameters
    ----------
    at_bound : bool
        With a force bound, start the final push's time scale at the shortest the bound allows (its magnitude at
        the bound) rather than at ``planner.push_tau`` (the fast strategy).
    """

    def __init__(self, at_bound: bool = False):
        self.at_bound = bool(at_bound)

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

        distance = seat_distance / (1.0 + 2.0 * budget) if seated else seat_distance
        toward_line = (dx > 0) == (s1 is Side.LEFT)
        tau = self._active_phase(state, c_start, theta1, distance, self.at_bound)
        self._approach(state, start_poly, p2_target, dx, toward_line)
        profile = FadeOut(tau=tau)
        design = design_push(p1, (math.copysign(distance, dx), 0.0), push_tol, k, profile)
        push = {"gamma": design.magnitude, "angle": 0.0 if dx >= 0 else math.pi, "distance": distance, "tau": tau}
        magnitudes = {"gamma_x": design.magnitude}
        if seated:
            dock, seat = self._seating(state, start_poly, p2_target, c_start, c_goal, target, direction, dy, distance,
                                       seat_distance, tau)
            # P1 approaches the dock's centre from the push's start (the dock is critically damped at the largest
            # gain of the budget): its points stay within the start's distance plus its radius
            check_hold_force(state, "seating dock", seat.dock_beta,
                             float(np.hypot(*(np.asarray(seat.dock_center) - c_start))) + p1.radius)
            fields = {s1: PushKind(**push, dock=dock), s2: DockKind(dock)}
            magnitudes["beta_dock"] = seat.dock_beta
            profile_text = f"FadeOut(tau={tau:.6g}); dock from t = {seat.dock_start:.6g}"
            duration = seat.duration
        else:
            fields = {s1: PushKind(**push), s2: NoField()}
            profile_text = f"FadeOut(tau={tau:.6g})"
            duration = design.duration
        state.centroid[Role.INSERTING] = c_goal
        state.add_stage(state.stage(
            "horizontal push", StageKind.HORIZONTAL_PUSH, fields, magnitudes, profile_text, duration,
            {Role.INSERTING: target, Role.INSERTED: state.pose(Role.INSERTED)},
            crossing={Role.INSERTING: tau * math.pi / 2}, planner=self,
            # a closed loop senses when the push is over and P1 still coasts in its half plane (it can brake)
            checkpoint=None if seated else tau * math.pi / 2,
        ))

    @staticmethod
    def _active_phase(state: PlanningState, c_start: np.ndarray, theta1: float, distance: float,
                      at_bound: bool = False) -> float:
        """The push's time scale: P1 must stay wholly in its half plane while the push is on (docs/notes.md: d1/d
        depends on ``a = k tau / rho``); repaired by lowering tau. Returns the tau to use."""
        problem, settings, k = state.problem, state.settings, state.damping
        p1, tol, s1 = problem.inserting, problem.tolerance, state.side(Role.INSERTING)
        rho1 = state.density(Role.INSERTING)
        dxmin, dxmax, _, _ = extents(p1, theta1)
        lead = -(c_start[0] + dxmax) if s1 is Side.LEFT else (c_start[0] + dxmin)
        margin = tol.position
        tau_force = push_tau_for_force(state, distance)
        # at the bound: as short as the bound allows, but no shorter than a = k tau / rho of 0.1 (d1/d = 0.109,
        # docs/notes.md): the push is then nearly an impulse, a shorter one saves no time and a far shorter one
        # would break the stage-duration budget (STAGE_BUDGET)
        tau = max(tau_force, 0.1 * rho1 / k) if at_bound and tau_force > 0 else max(settings.push_tau, tau_force)

        def active_distance(tau_: float) -> float:
            return cf.active_phase_fraction(rho1, k, tau_) * distance

        ok = active_distance(tau) <= lead - margin
        adjusted = False
        detail = (f"d1 = {active_distance(tau):.4g} of d = {distance:.4g} (d1/d = "
                  f"{cf.active_phase_fraction(rho1, k, tau):.4f} at k/rho = {k / rho1:.4g}, "
                  f"tau = {tau:.4g}); the leading edge is {lead:.4g} from the dividing line")
        # the smallest time scale tried: a = k tau / rho of 1e-3, where d1/d is about 1e-3 (docs/notes.md)
        tau_floor = max(1e-3 * rho1 / k, tau_force)
        room = 0.9 * (lead - margin)
        if not ok and settings.adjust and lead - margin > 0 and tau_floor < tau and active_distance(tau_floor) < room:
            tau_new = optimize.brentq(lambda t_: active_distance(t_) - room, tau_floor, tau, xtol=1e-12 * tau)
            detail = (f"push time scale lowered tau {tau:.4g} -> {tau_new:.4g}: d1 = {active_distance(tau_new):.4g} "
                      f"<= {lead - margin:.4g} (was {active_distance(tau):.4g}; d1/d "
                      f"{cf.active_phase_fraction(rho1, k, tau):.4f} -> "
                      f"{cf.active_phase_fraction(rho1, k, tau_new):.4f})")
            tau, ok, adjusted = tau_new, True, True
        if tau_force > settings.push_tau:
            detail += f"; tau at least {tau_force:.4g} for gamma <= max_force {settings.max_force:.6g}"
        state.check("active push phase", ok, detail, adjusted,
                    failure=f"active push phase: the inserting part would leave its half plane while the push "
                            f"is on (d1 = {active_distance(tau):.4g} > {lead - margin:.4g})"
                            + ("" if tau_force <= settings.push_tau else
                               f"; a push within max_force {settings.max_force:.6g} needs tau >= {tau_force:.4g}"))
        return tau

    @staticmethod
    def _approach(state: PlanningState, start_poly, p2_target, dx: float, toward_line: bool) -> None:
        """The approach path: the swept area must clear P2 until the final contact."""
        problem, tol, p1 = state.problem, state.problem.tolerance, state.problem.inserting
        blocked = swept_translation(start_poly, (dx, 0.0)).intersection(p2_target).area
        threshold = tol.overlap * min(p1.area, problem.inserted.area)
        clear = blocked <= threshold and toward_line
        state.check("approach path", clear,
                    f"swept area meets the inserted part in {blocked:.3g} (threshold {threshold:.3g})"
                    + ("" if toward_line else "; the target is not across the dividing line"),
                    failure="approach path: the horizontal push's swept area runs into the inserted part"
                    if toward_line else "approach path: the assembly position is not on the far side of the "
                                        "dividing line from the inserting part")

    @staticmethod
    def _seating(state: PlanningState, start_poly, p2_target, c_start, c_goal, target, direction, dy: float,
                 distance: float, seat_distance: float, tau: float):
        """The seating dock of a seat (:mod:`fieldassembly.assembly.planning.seating`) and its check."""
        problem, settings, k = state.problem, state.settings, state.damping
        p1, tol, budget = problem.inserting, problem.tolerance, settings.seating_budget
        threshold = tol.overlap * min(p1.area, problem.inserted.area)
        pad = max(CORRIDOR_PAD * p1.radius, 2.0 * budget * abs(dy))
        clearance = corridor_clearance(p1, problem.inserted)
        seat = design_seating(p1, start_poly, p2_target, c_start, c_goal, direction, budget, 0.5 * tol.position,
                              pad, clearance, k, tau, settings.settle_fraction * tol.position)
        dock = Dock(seat.dock_beta, seat.dock_center, seat.dock_start, seat.corridor, pad, clearance)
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
        return dock, seat

    def _vertical(self, state: PlanningState, c_start: np.ndarray, dy: float, push_tol: float,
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
        tau = max(settings.push_tau, push_tau_for_force(state, abs(dy)))
        profile = FadeOut(tau=tau)
        design = design_push(p1, (0.0, dy), push_tol, k, profile)
        push = {"gamma": design.magnitude, "angle": math.copysign(math.pi / 2, dy), "distance": abs(dy),
                "tau": tau}
        hold, duration, magnitudes, profile_text = None, design.duration, {"gamma_y": design.magnitude}, \
            f"FadeOut(tau={tau:g})"
        if budget is not None:
            rho = p1.density
            beta = k * k / (4.0 * rho * (1.0 + budget))
            t_hold = profile.duration
            reach, speed = (float(v) for v in cf.fadeout_response(design.magnitude / rho, k / rho, profile.tau,
                                                                   t_hold))
            duration = t_hold + max(
                cf.centering_settle_time(g * reach - abs(dy), push_tol, rho, k, beta * h, g * speed)
                for g in (1.0 - budget, 1.0 + budget) for h in (1.0 - budget, 1.0 + budget))
            hold = RadialHold(beta, c_start + np.array([0.0, dy]), t_hold)
            check_hold_force(state, "alignment hold", beta, max(abs(g * reach - abs(dy)) + g * speed * rho / k
                                                                for g in (1.0 - budget, 1.0 + budget)) + p1.radius)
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
        state.add_stage(state.stage(
            "vertical push", StageKind.VERTICAL_PUSH,
            {state.side(Role.INSERTING): PushKind(**push, hold=hold),
             state.side(Role.INSERTED): RadialKind(state.stiffness[Role.INSERTED], state.origin(Role.INSERTED),
                                                   hold=True)},
            magnitudes, profile_text, duration, state.poses(), planner=self,
            # a closed loop senses when the push is over (the hold not yet on): P1's path shows the push's direction
            checkpoint=profile.duration,
        ))

    # -- the closed loop (fieldassembly.assembly.planning.policy) --------------------------------

    def measure(self, stage, before, run) -> None:
        """The push gain: P1's sensed travel along a plain push over its commanded distance (the longest so far).

        A push with a radial hold or a dock ends where their equilibrium is, whatever the gain: not measured.
        """
        kind = _plain_push(stage.acting(Role.INSERTING))
        if kind is None or before is None:
            return
        sigma = run.settings.sensing.sigmas[0]
        commanded = np.asarray(kind.distance, dtype=float) * np.ones(run.n)
        angle = np.asarray(kind.angle, dtype=float) * np.ones(run.n)
        moved = run.sensed[Role.INSERTING][:, :2] - before[Role.INSERTING][:, :2]
        travelled = moved[:, 0] * np.cos(angle) + moved[:, 1] * np.sin(angle)
        usable = (commanded >= MIN_GAIN_MOTION_SIGMAS * sigma) & (commanded > run.gain_weight["push"]) & run.active
        usable &= (travelled >= GAIN_RANGE[0] * commanded) & (travelled <= GAIN_RANGE[1] * commanded)
        safe = np.where(usable, commanded, 1.0)
        run.gain["push"] = np.where(usable, travelled / safe, run.gain["push"])
        run.gain_weight["push"] = np.where(usable, commanded, run.gain_weight["push"])

    def prepare(self, stage, run):
        """Before the final push: a push across it that takes out P1's lateral offset from the line through its
        sensed target (relative to P2's sensed pose), where above the threshold; P2 held by its radial field."""
        if stage.crossing_after is None:
            return None
        push = stage.acting(Role.INSERTING)
        n = np.array([math.cos(float(push.angle)), math.sin(float(push.angle))])
        m = np.array([-n[1], n[0]])
        offset = (run.sensed_inserting_target() - run.sensed[Role.INSERTING][:, :2]) @ m
        need = np.abs(offset) > run.thresholds.position
        if not need.any():
            return None
        side1, side2 = stage.side_of(Role.INSERTING), stage.side_of(Role.INSERTED)
        angle = math.atan2(m[1], m[0]) + np.where(offset < 0, math.pi, 0.0)
        kind = _corrective_push(run, np.where(need, np.abs(offset), 0.0), angle)
        hold = RadialKind(run.plan.magnitudes[f"beta_r{Role.INSERTED.key}"], run.problem.workspace.origin(side2),
                          hold=True)
        fields = {side1: kind.perturbed(run.true_gains), side2: hold.perturbed(run.true_gains)}
        return StagePlan("lateral correction", StageKind.CORRECTION, fields, {"gamma_lateral": kind.gamma},
                         f"FadeOut(tau={kind.tau:.6g})", _push_duration(run, kind, need), {},
                         {r: PartMotion(stage.side_of(r)) for r in ROLES}, stage.line, self)

    def reaim(self, stage, run):
        """The final push re-aimed from the sensed poses of both parts (:func:`_reaim_final_push`)."""
        if stage.crossing_after is None:
            return stage
        return _reaim_final_push(self, stage, run)

    def checkpoint(self, stage, before, run):
        """At the end of a final push's active phase (P1 coasting, still in its half plane): the push gain from the
        travel so far, P1's predicted stop, and for the trials where it misses the sensed target by more than the
        threshold a correction from there on (:func:`_brake`), so that an overshoot is braked before it reaches P2."""
        if stage.crossing_after is None:
            _measure_push(stage, before, run)
            return None
        push = _plain_push(stage.acting(Role.INSERTING))
        if push is None or stage.checkpoint is None:
            return None
        if before is None:
            # nothing sensed before the push: it starts where the plan put P1
            index = run.plan_index_of(stage)
            start = run.problem.inserting.centroid_world(run.plan.stages[index - 1].predicted_end[Role.INSERTING])
            before = {Role.INSERTING: np.tile([*start, 0.0], (run.n, 1))}
        return _brake(self, stage, push, before, run)

    def correct(self, stage, run):
        """After a final push into a free-space target: a push toward the sensed target (relative to P2's sensed
        pose) where the error is above the threshold, confined to P1's approach corridor (P2 outside it). On a
        seat, a jam is backed off and seated again (:func:`_reseat`)."""
        if stage.crossing_after is not None and getattr(stage.acting(Role.INSERTING), "dock", None) is not None:
            return _reseat(self, stage, run)
        if stage.crossing_after is None or _plain_push(stage.acting(Role.INSERTING)) is None:
            return None
        error = run.sensed_inserting_target() - run.sensed[Role.INSERTING][:, :2]
        distance = np.hypot(error[:, 0], error[:, 1])
        need = distance > run.thresholds.position
        if not need.any():
            return None
        corridor = _run_corridor(run, stage)
        angle = np.arctan2(error[:, 1], error[:, 0])
        push = _corrective_push(run, np.where(need, distance, 0.0), angle)
        kind = CorridorKind(push, corridor).perturbed(run.true_gains)
        side1, side2 = stage.side_of(Role.INSERTING), stage.side_of(Role.INSERTED)
        parts = {Role.INSERTING: PartMotion(side1, 0.0), Role.INSERTED: PartMotion(side2, None, NoField())}
        return StagePlan("push correction", StageKind.CORRECTION, {side1: kind, side2: kind},
                         {"gamma_correction": push.gamma}, f"FadeOut(tau={push.tau:.6g}) in P1's corridor",
                         _push_duration(run, push, need), {}, parts, stage.line, self)


def _plain_push(kind):
    """The push without a hold or a dock that moves P1 (itself, or inside a corridor), or None."""
    inner = kind.inner if isinstance(kind, CorridorKind) else kind
    if isinstance(inner, PushKind) and inner.hold is None and inner.dock is None:
        return inner
    return None


def _corrective_push(run, distance: np.ndarray, angle) -> PushKind:
    """A push for ``distance`` (N,) along ``angle`` divided by the measured push gain (eq. 17 inverted), commanded
    against the measured push direction (:func:`_direction_turn`)."""
    profile = FadeOut(tau=run.plan.settings.push_tau)
    commanded = distance / run.gain["push"]
    gamma = commanded / cf.damping_reciprocal(run.problem.damping, profile)
    angle = np.asarray(angle, dtype=float) * np.ones(run.n)
    return PushKind(gamma, angle - _direction_turn(run, commanded), commanded, profile.tau)


def _measure_push(stage, before, run) -> None:
    """The push gain and direction of the array, from P1's path at the checkpoint of a push before the final one.

    At the checkpoint (the end of the push's active phase, before an alignment hold pulls P1 back) P1 has moved
    ``along`` the push and ``across`` it. The gain is ``along`` over the travel of eq. 17's fade-out response there
    at gain 1 under the measured damping (a push with a hold ends in the hold's equilibrium and tells nothing of it at
    its end), kept as the gain of a whole travel (:func:`_whole_travel_gain`). An array turned
    by ``delta`` turns every push by it (``FieldGains.push_angle``), and ``across = along tan(delta)``:
    ``delta = atan2(across, along)`` is kept where it stands out of the noise of two sensings,
    ``THRESHOLD_SIGMAS sqrt(2) sigma / along``. Both need ``along`` of at least ``MIN_GAIN_MOTION_SIGMAS`` sensing
    sigmas, and a longer travel than the one they were last measured on.
    """
    if before is None:
        return
    kind = stage.acting(Role.INSERTING)
    p1 = run.problem.inserting
    angle = float(kind.angle)
    n = np.array([math.cos(angle), math.sin(angle)])
    moved = run.sensed[Role.INSERTING][:, :2] - before[Role.INSERTING][:, :2]
    along, across = moved @ n, moved @ np.array([-n[1], n[0]])
    sigma = run.settings.sensing.sigmas[0]
    long_enough = along >= MIN_GAIN_MOTION_SIGMAS * sigma
    nominal, _ = cf.fadeout_response(float(kind.gamma) / p1.density, run.damping / p1.density, float(kind.tau),
                                     float(stage.checkpoint))
    gain = long_enough & (along > run.gain_weight["push"])
    run.gain["push"] = np.where(gain, _whole_travel_gain(run, along / nominal), run.gain["push"])
    run.gain_weight["push"] = np.where(gain, along, run.gain_weight["push"])
    usable = long_enough & (along > run.gain_weight["push_angle"])
    safe = np.where(usable, along, 1.0)
    turn = np.arctan2(across, safe)
    usable &= np.abs(turn) > THRESHOLD_SIGMAS * math.sqrt(2.0) * sigma / safe
    run.gain["push_angle"] = np.where(usable, turn, run.gain["push_angle"])
    run.gain_weight["push_angle"] = np.where(usable, along, run.gain_weight["push_angle"])


def _whole_travel_gain(run, gain: np.ndarray) -> np.ndarray:
    """A push gain measured on the response under each trial's measured damping (``run.damping``), as the gain of
    the push's whole travel that the plan's laws (eq. 17 with the plan's ``k``) are divided by: the travel is
    ``gain gamma G / k`` on the surface and ``gamma G / k_plan`` in the plan."""
    return gain * run.problem.damping / run.damping


def _direction_turn(run, distance) -> np.ndarray:
    """The measured turn of the array's pushes, where it would move P1 across a push of ``distance`` by more than
    the aim threshold (0 elsewhere, and where none was measured): what a push is commanded against."""
    turn = run.gain["push_angle"]
    return np.where(np.abs(turn) * np.abs(np.asarray(distance, dtype=float)) > run.thresholds.aim, turn, 0.0)


def _push_duration(run, push: PushKind, need: np.ndarray) -> np.ndarray:
    """The settle time of each trial's corrective push to the push tolerance (0 where nothing is corrected)."""
    profile = FadeOut(tau=push.tau)
    tol = run.plan.settings.settle_fraction * run.problem.tolerance.position
    settle = cf.first_order_settle_time(np.where(need, push.gamma, 1.0), run.problem.inserting.density,
                                        run.problem.damping, profile, tol)
    return np.where(need, settle, 0.0)


CORRIDOR_REACH = 1.5
"""The approach corridor of a free-space target reaches this many times the final push's distance (so a push
gain up to 1.5 leaves P1 inside it)."""


CORRIDOR_GAP_SHARE = 0.25
"""The approach corridor keeps this share of the fit's gap at a free-space target away from P2."""


def approach_corridor(problem, plan, stage) -> Corridor:
    """P1's corridor for corrections after the final push ``stage``: its padded swept area from the push's start
    to ``CORRIDOR_REACH`` times its distance, with P2 at its target grown by the corridor clearance cut out."""
    index = plan.stages.index(stage) if stage in plan.stages else plan.final_push_index
    start = plan.stages[index - 1].predicted_end[Role.INSERTING]
    p1, p2 = problem.inserting, problem.inserted
    c_start = p1.centroid_world(start)
    c_goal = p1.centroid_world(plan.targets[Role.INSERTING])
    delta = CORRIDOR_REACH * (c_goal - c_start)
    length = float(np.hypot(*delta))
    n = delta / length
    pad = CORRIDOR_PAD * p1.radius
    p2_target = p2.polygon_world(plan.targets[Role.INSERTED])
    # away from P2 by a quarter of the fit's gap at the target (at least the seating corridor's clearance): a
    # P2 that moved or turned less than that stays outside
    gap = float(p1.polygon_world(plan.targets[Role.INSERTING]).distance(p2_target))
    clearance = max(corridor_clearance(p1, p2), CORRIDOR_GAP_SHARE * gap)
    grown = p2_target.buffer(clearance, join_style="mitre", mitre_limit=10.0)
    rings = corridor_pieces(p1.polygon_world(start), grown, delta, n, pad, p1.radius)
    return Corridor(rings, tuple(c_start), tuple(n), length, pad, clearance)


def _run_corridor(run, stage) -> Corridor:
    """The run's approach corridor for corrections after the final push ``stage`` (:func:`approach_corridor`, built
    once per run)."""
    corridor = run.cache.get("approach corridor")
    if corridor is None:
        corridor = run.cache["approach corridor"] = approach_corridor(run.problem, run.plan, stage)
    return corridor


def _reaim_final_push(planner, stage, run):
    """The final push aimed at P1's target relative to P2's sensed pose (the estimate of its sensings): the push's
    distance from P1's sensed centroid along the push (over the measured push gain, where one is known) and, on
    a seat, the dock's centre on the sensed seat. Trials whose sensed target and start lie within ``aim`` of the
    plan's keep the plan's values exactly."""
    nominal = run.plan.stages[run.plan_index_of(stage)]
    side1 = nominal.side_of(Role.INSERTING)
    push = nominal.fields[side1]
    if not isinstance(push, PushKind):
        return stage
    p1 = run.problem.inserting
    angle = float(push.angle)
    n = np.array([math.cos(angle), math.sin(angle)])
    target = run.sensed_inserting_target()
    c1 = run.sensed[Role.INSERTING][:, :2]
    planned_target = p1.centroid_world(run.plan.targets[Role.INSERTING])
    planned_start = p1.centroid_world(run.plan.stages[run.plan_index_of(stage) - 1].predicted_end[Role.INSERTING])
    aim = run.thresholds.aim
    turn = _direction_turn(run, float(push.distance))
    moved = (np.hypot(*(target - planned_target).T) > aim) | (np.hypot(*(c1 - planned_start).T) > aim) | (turn != 0)
    if not moved.any():
        return stage
    budget = run.plan.settings.seating_budget
    reach = (target - c1) @ n
    distance = np.where(run.gain_weight["push"] > 0, reach / run.gain["push"], reach)
    if push.dock is not None:
        distance = distance / (1.0 + 2.0 * budget)
    gamma = np.maximum(distance, 0.0) / cf.damping_reciprocal(run.problem.damping, FadeOut(tau=push.tau))
    dock = None
    if push.dock is not None:
        depth = np.asarray(push.dock.center) - planned_target
        dock = dataclasses.replace(push.dock, center=target + depth)
    aimed = dataclasses.replace(push, gamma=gamma, angle=angle - turn, distance=np.maximum(distance, 0.0), dock=dock)
    fields = {side1: aimed.perturbed(run.true_gains)}
    if dock is not None:
        other = nominal.side_of(Role.INSERTED)
        fields[other] = DockKind(dock).perturbed(run.true_gains)
    return stage.blend(stage.with_fields(fields), moved)


def _brake(planner, stage, push: PushKind, before: dict, run):
    """``(cut, correction)`` at the checkpoint of a plain final push (see ``PushPlanner.checkpoint``).

    The travel so far over the nominal travel at the checkpoint (eq. 17's fade-out response at gain 1, under the
    measured damping) is the push gain, ``g`` as a whole-travel gain (:func:`_whole_travel_gain`); P1 then stops at
    ``start + g d n`` (its free coast). Where that misses the sensed target by
    more than the threshold, a push in P1's corridor for the difference (over ``g``) starts at once; it lasts until
    both its own response and the coast it adds to have settled to the push tolerance.
    """
    p1, k = run.problem.inserting, run.damping
    rho, t_c = p1.density, float(stage.checkpoint)
    n = np.array([math.cos(float(push.angle)), math.sin(float(push.angle))])
    nominal_travel, nominal_speed = cf.fadeout_response(float(push.gamma) / rho, k / rho, push.tau, t_c)
    start = before[Role.INSERTING][:, :2]
    now = run.sensed[Role.INSERTING][:, :2]
    measured = ((now - start) @ n) / nominal_travel
    measured = np.where(np.isfinite(measured) & (measured > 0.0), measured, 1.0)
    gain = _whole_travel_gain(run, measured)
    stop = start + (gain * float(push.distance))[:, None] * n
    miss = run.sensed_inserting_target() - stop
    # the predicted stop carries the sensing noise of the travel so far (two sensings of P1, the one here a single
    # frame of a moving part) scaled up to the whole push: a miss within THRESHOLD_SIGMAS of it is left to the
    # correction after the push, where P1 at rest is sensed better (on the default example at sigma 2e-4 the
    # noise is 1e-3, three times the threshold, and the push would be cut in most trials with nothing wrong)
    noise = THRESHOLD_SIGMAS * math.sqrt(2.0) * run.settings.sensing.sigmas[0] * float(push.distance) / nominal_travel
    cut = np.hypot(miss[:, 0], miss[:, 1]) > np.maximum(run.thresholds.position, noise)
    if not cut.any():
        return None
    run.gain["push"] = np.where(cut, gain, run.gain["push"])
    run.gain_weight["push"] = np.where(cut, float(push.distance), run.gain_weight["push"])
    distance = np.hypot(miss[:, 0], miss[:, 1])
    correction = _corrective_push(run, np.where(cut, distance, 0.0), np.arctan2(miss[:, 1], miss[:, 0]))
    corridor = _run_corridor(run, stage)
    kind = CorridorKind(correction, corridor).perturbed(run.true_gains)
    tol = run.plan.settings.settle_fraction * run.problem.tolerance.position
    a = k / rho
    coast = np.log(np.maximum(measured * nominal_speed / (a * tol), 1.0)) / a
    duration = np.maximum(_push_duration(run, correction, cut), np.where(cut, coast, 0.0))
    side1, side2 = stage.side_of(Role.INSERTING), stage.side_of(Role.INSERTED)
    parts = {Role.INSERTING: PartMotion(side1, 0.0), Role.INSERTED: PartMotion(side2, None, NoField())}
    return cut, StagePlan("push correction", StageKind.CORRECTION, {side1: kind, side2: kind},
                          {"gamma_correction": correction.gamma}, f"FadeOut(tau={correction.tau:.6g}) in P1's corridor",
                          duration, {}, parts, stage.line, planner)


def _reseat(planner, stage, run):
    """After a seating push: a sensed jam backed off, then seated again.

    docs/feedback.md, "Jams: backed off and seated again".

    A pair at rest whose sensed P1 lies more than the position tolerance from its target relative to P2's estimate
    did not seat: P1 wedged short of the seat or slid across P2's face, and P2, free during the dock, was pressed
    on and turned with it. A second dock alone would press the pair on together (friction holds them), so first
    :func:`_back_off` pulls P1 clear of P2 with P2 held, then :func:`_redock` presses it home from there. Both need
    two of the stage's corrections; a trial with fewer left is left as it is.
    """
    backed = run.midway.pop("backed off", None)
    if backed is not None:
        return _redock(planner, stage, run, backed[Role.INSERTING])
    if run.corrections_left < 2:
        return None
    error = run.sensed_inserting_target() - run.sensed[Role.INSERTING][:, :2]
    jammed = (np.hypot(error[:, 0], error[:, 1]) > run.problem.tolerance.position) & ~run.detached
    if not jammed.any():
        return None
    run.midway["backed off"] = {Role.INSERTING: jammed}
    return _back_off(planner, stage, run, jammed)


def _sensed_polygon(part, sensed_row: np.ndarray):
    return part.polygon_world(part.pose_from_centroid(sensed_row[:2], float(sensed_row[2])))


def _back_off(planner, stage, run, jammed: np.ndarray) -> StagePlan:
    """P1 pushed back against the final push, inside its approach corridor, until its front is a handover margin
    behind P2's rear (:func:`~fieldassembly.assembly.planning.seating.backoff_distance`, from the sensed poses),
    while a radial hold confined to P2 grown by the margin (:class:`HeldKind`) keeps P2 from being dragged along
    and pulls it back to its target; P1's band within the margin of P2 feels the hold too until it is clear."""
    p1, p2 = run.problem.inserting, run.problem.inserted
    push = stage.acting(Role.INSERTING)
    angle = float(push.angle)
    n = np.array([math.cos(angle), math.sin(angle)])
    m = np.array([-n[1], n[0]])
    margin = handover_margin(p1, p2)
    back_n = np.zeros(run.n)
    for row in np.flatnonzero(jammed):
        poly1 = _sensed_polygon(p1, run.sensed[Role.INSERTING][row])
        poly2 = _sensed_polygon(p2, run.sensed[Role.INSERTED][row])
        back_n[row] = backoff_distance(np.asarray(poly1.exterior.coords), np.asarray(poly2.exterior.coords), n,
                                       margin)
    region = tuple(convex_decomposition(_sensed_union(run, Role.INSERTED, jammed, margin)))
    corridor = _run_corridor(run, stage)
    # back along the push, and across it onto the line through the sensed target, from which the dock seats P1 again
    across = (run.sensed_inserting_target() - run.sensed[Role.INSERTING][:, :2]) @ m
    move = -back_n[:, None] * n + np.where(jammed, across, 0.0)[:, None] * m
    back = _corrective_push(run, np.where(jammed, np.hypot(move[:, 0], move[:, 1]), 0.0),
                            np.arctan2(move[:, 1], move[:, 0]))
    beta = run.plan.magnitudes[f"beta_r{Role.INSERTED.key}"]
    kind = HeldKind(CorridorKind(back, corridor), beta, run.problem.inserted.centroid_world(
        run.plan.targets[Role.INSERTED]), region).perturbed(run.true_gains)
    tol = run.plan.settings.settle_fraction * run.problem.tolerance.position
    offset = np.hypot(*(run.sensed[Role.INSERTED][:, :2] - np.asarray(kind.center)).T)
    hold = np.array([cf.centering_settle_time(float(x), tol, p2.density, run.problem.damping, beta)
                     if need else 0.0 for x, need in zip(offset, jammed)])
    duration = np.maximum(_push_duration(run, back, jammed), hold)
    side1, side2 = stage.side_of(Role.INSERTING), stage.side_of(Role.INSERTED)
    parts = {Role.INSERTING: PartMotion(side1, 0.0), Role.INSERTED: PartMotion(side2)}
    return StagePlan("back-off", StageKind.CORRECTION, {side1: kind, side2: kind},
                     {"gamma_back": back.gamma, "beta_hold": beta}, f"FadeOut(tau={back.tau:.6g}) in P1's corridor, "
                     "P2 held", duration, {}, parts, stage.line, planner)


def _sensed_union(run, role: Role, rows: np.ndarray, grow: float = 0.0):
    """A part at its sensed pose (grown by ``grow``), over the trials ``rows`` (a mask): their union."""
    part = run.problem.part(role)
    polygons = [_sensed_polygon(part, run.sensed[role][row]) for row in np.flatnonzero(rows)]
    return shapely.union_all([p.buffer(grow, join_style="mitre", mitre_limit=10.0) if grow else p for p in polygons])


def _redock(planner, stage, run, backed: np.ndarray) -> StagePlan:
    """P1, backed off its jam, pressed home by the seating dock alone: its centre on the seat as P2's estimate now
    places it, from the stage's start; the stage lasts until the slowest case (dock gain ``1 - b``) is within the
    press depth and the settle tolerance of the centre, plus one slow time constant (as the seating push's dock).

    The dock's corridor is P1's swept area from where it was backed off to the seat with P2 cut out at its *sensed*
    pose (grown by the corridor's clearance): the jam left P2 off its target and turned, where the plan's corridor
    would reach into it and the dock would pull on it (t_slot: the pair turned 4e-3 rad, P1 0.011 off across the
    seat). P2 is free, as in the seating push: a radial hold exerts no torque (eq. 10), and held against the press
    the pair turns on."""
    push = stage.acting(Role.INSERTING)
    dock = push.dock
    p1 = run.problem.inserting
    n = np.array([math.cos(float(push.angle)), math.sin(float(push.angle))])
    planned_target = p1.centroid_world(run.plan.targets[Role.INSERTING])
    depth = np.asarray(dock.center, dtype=float) - planned_target
    center = run.sensed_inserting_target() + depth
    gap = (center - run.sensed[Role.INSERTING][:, :2]) @ n
    budget = run.plan.settings.seating_budget
    near = float(np.hypot(*depth)) + run.plan.settings.settle_fraction * run.problem.tolerance.position
    beta = float(np.asarray(dock.beta).reshape(-1)[0]) * (1.0 - budget)
    k, rho = run.problem.damping, p1.density
    slow = cf.slowest_decay_rate(k / rho, beta / rho)
    duration = np.array([cf.centering_settle_time(max(float(g), 0.0), near, rho, k, beta) + 1.0 / slow if b else 0.0
                         for g, b in zip(gap, backed)])
    rows = np.flatnonzero(backed)
    held = _sensed_union(run, Role.INSERTED, backed, dock.clearance)
    reach = float(np.max(gap[rows]))
    corridor = corridor_pieces(_sensed_union(run, Role.INSERTING, backed), held, reach * n, n, dock.pad, p1.radius)
    redock = dataclasses.replace(dock, center=center, start=0.0, corridor=corridor)
    kind = DockKind(redock).perturbed(run.true_gains)
    side1, side2 = stage.side_of(Role.INSERTING), stage.side_of(Role.INSERTED)
    parts = {Role.INSERTING: PartMotion(side1, 0.0), Role.INSERTED: PartMotion(side2, None, NoField())}
    return StagePlan("re-seat", StageKind.CORRECTION, {side1: kind, side2: kind}, {"beta_dock": redock.beta},
                     "dock from t = 0", duration, {}, parts, stage.line, planner)
