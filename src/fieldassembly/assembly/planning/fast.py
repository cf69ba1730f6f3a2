"""The fast strategy's stage planner: centering and rotation at once, each part centred where its push starts.

Conventions: ``docs/conventions.md``; the design, the coupling bound and the measured times are in
``docs/strategies.md`` ("The fast strategy"). :class:`CenterAndTurnPlanner` plans one stage in which each half
plane carries a radial field and a dynamic curl about the same centre, ``f = -beta_r r + beta g(t/tau) rot90(r)``
with ``r = p - o`` (eqs. 6 and 11; the kind ``curl + radial hold``).

* **The turn is exact.** While a part lies wholly in its half plane its torque about its centroid does not depend
  on where it is (docs/notes.md, "Resultants of affine fields"): the radial part exerts none (eq. 10) and the
  curl's is ``beta g J``, so the part turns by eq. 15 while it centres.
* **The coupling is the drift.** With the offset as a complex number ``z = (c - o)_x + i (c - o)_y`` the centroid
  obeys ``rho z'' + k z' + (beta_r - i beta g(t)) z = 0``: linear over the complex numbers, so every start moves
  as ``z(t) = phi(t) z0`` with one complex ``phi`` from ``phi(0) = 1``, ``phi'(0) = 0``
  (:func:`offset_response`). The energy ``E = rho |z'|^2 / 2 + beta_r |z|^2 / 2`` obeys
  ``E' = -k |z'|^2 + beta g Im(conj(z') z) <= (beta^2 g^2 / (2 k beta_r)) E``, so
  ``|phi(t)| <= exp(beta^2 tau (3 pi / 4 - 2) / (4 k beta_r))`` (:func:`coupling_bound`): the curl can stretch the
  worst offset by at most that factor, and :func:`offset_response` measures the factor itself.
* **The paper's checks hold.** The overshoot and half-plane check becomes exact at every sample: the allowed
  centroids of a part at its sensed angle form a box ``B0``, the image of a box under ``z0 -> phi z0`` is the
  parallelogram of its corners' images, so each part lies in its half plane at time ``t`` for every start exactly
  when the four corners ``phi(t) (b - o)`` lie in the box allowed at its angle ``theta(t)`` (eq. 15's response).
  The force bound is checked on the same samples: ``|f| <= (|phi| D + R) sqrt(beta_r^2 + beta^2 g^2)``. Repair:
  the curl's time scale is doubled (a slower, weaker curl), at most :data:`REPAIRS` times.
* **P1 starts on its line.** P1's field is centred on the line through its assembled position parallel to the
  final push, in the middle of its half plane's width, where it can turn; an asymmetric pair then needs no
  vertical push (the push planner finds the pair aligned). Where that centre fails the checks, P1 is centred on
  its half plane's origin as in the paper.

The push that follows is the paper's :class:`~fieldassembly.assembly.planning.push.PushPlanner`, which keeps its
own checks (active phase, swept area, seating) and sets its magnitudes at the force bound.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import integrate

from fieldassembly.assembly.planning.kinds import CurlKind
from fieldassembly.assembly.planning.plan import StageKind, StagePlan
from fieldassembly.assembly.planning.stages import PlanningState, RotationPlanner
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role, allowed_centroids
from fieldassembly.geometry.pose import wrap_angle
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.profiles import FadeOut

__all__ = ["CenterAndTurnPlanner", "offset_response", "coupling_bound", "REPAIRS", "SAMPLES"]

REPAIRS = 8
"""How many times the combined stage's curl time scale may be doubled to pass its checks."""

SAMPLES = 4000
"""Samples of :func:`offset_response` over the stage (the half-plane, force and settle checks read them)."""

_G2 = 3.0 * math.pi / 4.0 - 2.0
"""``integral of (1 - sin s)^2 ds`` over ``[0, pi/2]``: the FadeOut profile's squared integral per unit tau."""


def coupling_bound(density: float, damping: float, stiffness: float, beta: float, tau: float) -> float:
    """The proven bound on ``|phi(t)|`` of a radial field ``stiffness`` plus a FadeOut curl ``beta`` (module docstring).

    Examples
    --------
    >>> coupling_bound(1.0, 0.3, 1.0, 0.0, 1.0)
    1.0
    """
    return math.exp(min(beta * beta * tau * _G2 / (4.0 * damping * stiffness), 700.0))


def offset_response(density: float, damping: float, stiffness: float, beta: float, tau: float, t) -> np.ndarray:
    """``phi(t)``: the complex factor that carries a start offset ``z0`` to ``z(t) = phi(t) z0`` from rest.

    Solves ``rho z'' + k z' + (beta_r - i beta g(t/tau)) z = 0``, ``z(0) = 1``, ``z'(0) = 0`` with ``solve_ivp``
    (DOP853, rtol 1e-11) over the curl's active phase, then the free oscillator (eq. 8) in closed form.
    """
    t = np.asarray(t, dtype=float)
    rho, k, w_sq = density, damping, stiffness / density
    end = tau * math.pi / 2.0

    def rhs(s, y):
        z, u = y[0] + 1j * y[1], y[2] + 1j * y[3]
        g = max(1.0 - math.sin(s / tau), 0.0) if s <= end else 0.0
        acc = -(k / rho) * u - (w_sq - 1j * beta * g / rho) * z
        return [u.real, u.imag, acc.real, acc.imag]

    inside = t[t <= end]
    sol = integrate.solve_ivp(rhs, (0.0, end), [1.0, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                              t_eval=np.unique(np.append(inside, end)), dense_output=False)
    z_end = sol.y[0, -1] + 1j * sol.y[1, -1]
    u_end = sol.y[2, -1] + 1j * sol.y[3, -1]
    out = np.empty(t.shape, dtype=complex)
    mask = t <= end
    lookup = dict(zip(sol.t, sol.y[0] + 1j * sol.y[1]))
    out[mask] = [lookup[s] for s in t[mask]]
    after = t[~mask] - end
    if after.size:
        # the real oscillator acts on the real and imaginary parts alike
        x_r, _ = cf.oscillator_response(z_end.real, u_end.real, k / rho, w_sq, after)
        x_i, _ = cf.oscillator_response(z_end.imag, u_end.imag, k / rho, w_sq, after)
        out[~mask] = np.asarray(x_r) + 1j * np.asarray(x_i)
    return out


def _corners(part, theta: float, bounds) -> np.ndarray:
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, bounds)
    return np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])


class CenterAndTurnPlanner(RotationPlanner):
    """Stages 1 and 2 of the paper in one: a radial field and a curl about the same centre in each half plane."""

    def plan(self, state: PlanningState) -> None:
        settings = state.settings
        centers = self._centers(state)
        targets = {}
        for r in (Role.INSERTED, Role.INSERTING):
            targets[r] = state.target_angle(r)
            state.angle[r], start = targets[r], state.angle[r]
            targets[r] = (start, targets[r])
        # one time scale for both curls (the closed loop reads one checkpoint): the longest either part needs
        tau = settings.rotation_tau
        for _ in range(REPAIRS + 1):
            designs = {r: self._design(state, r, centers[r], targets[r], tau) for r in ROLES}
            if designs[Role.INSERTING] is None and not np.allclose(centers[Role.INSERTING],
                                                                   state.origin(Role.INSERTING)):
                centers[Role.INSERTING] = state.origin(Role.INSERTING)
                designs[Role.INSERTING] = self._design(state, Role.INSERTING, centers[Role.INSERTING],
                                                       targets[Role.INSERTING], tau)
            if any(d is None for d in designs.values()):
                break
            longest = max(float(d[0].tau) for d in designs.values())
            if longest == tau:
                break
            tau = longest
        fields, magnitudes = {}, {}
        for r in ROLES:
            design = designs[r] or self._design(state, r, centers[r], targets[r], tau, record_failure=True)
            kind, duration, ok, detail = design
            designs[r] = design
            state.check(f"centering and rotation ({r})", ok, detail, adjusted=ok and kind.tau > settings.rotation_tau,
                        failure=f"centering and rotation: the {r} part {detail}")
            fields[state.side(r)] = kind
            magnitudes[f"beta_r{r.key}"] = float(kind.hold_beta_r)
            magnitudes[f"beta_{r.key}"] = float(kind.beta)
            state.stiffness[r] = float(kind.hold_beta_r)
            state.centroid[r] = np.asarray(centers[r], dtype=float)
        tau = max(float(d[0].tau) for d in designs.values())
        state.add_stage(state.stage("centering and rotation", StageKind.ROTATION, fields,
                                    {key: magnitudes[key] for key in sorted(magnitudes)},
                                    f"radial, and curl FadeOut(tau={tau:.6g})", max(d[1] for d in designs.values()),
                                    state.poses(), planner=self, checkpoint=tau * math.pi / 2))
        if settings.max_force is not None and all(d[2] for d in designs.values()):
            state.check("force bound (centering and rotation)", True,
                        f"|f| <= max_force {settings.max_force:.6g} at every sample on both parts")

    @staticmethod
    def _centers(state: PlanningState) -> dict:
        """P2 on its half plane's origin; P1 on the line through its assembled position there (module docstring)."""
        centers = {r: state.origin(r) for r in ROLES}
        p2 = state.problem.inserted.pose_from_centroid(centers[Role.INSERTED], state.target_angle(Role.INSERTED))
        goal = state.problem.inserting.centroid_world(state.problem.assembly.inserting_target(p2))
        bounds = state.problem.workspace.half_bounds(state.side(Role.INSERTING))
        radius = state.problem.inserting.radius
        candidate = np.array([centers[Role.INSERTING][0], goal[1]])
        if bounds[2] + radius <= candidate[1] <= bounds[3] - radius:
            centers[Role.INSERTING] = candidate
        return centers

    def _design(self, state: PlanningState, role: Role, center, angles: tuple, tau: float,
                record_failure: bool = False):
        """The combined field of one part from ``angles`` (sensed, assembled) with the curl's time scale at least
        ``tau``, and its duration; None when no repair passes the checks."""
        problem, settings, k = state.problem, state.settings, state.damping
        part, rho = problem.part(role), problem.part(role).density
        bounds = problem.workspace.half_bounds(state.side(role))
        theta0, target = angles
        turn = wrap_angle(target - theta0)
        corners = _corners(part, theta0, bounds) - center
        offset = float(np.max(np.hypot(corners[:, 0], corners[:, 1])))
        beta_r = state.stiffness[role]
        force = settings.max_force
        if force is not None:
            beta_r = min(beta_r, force / (math.sqrt(2.0) * (offset + part.radius)))
        tol_pos = settings.settle_fraction * problem.tolerance.position
        tol_rot = settings.settle_fraction * problem.tolerance.orientation
        last = "no attempt"
        for _ in range(REPAIRS + 1):
            profile = FadeOut(tau=tau)
            beta = cf.curl_beta_for_angle(turn, k, profile)
            # the samples reach past the centering's settle time from the worst offset: the curl is over by then
            horizon = 2.0 * (profile.duration + cf.centering_settle_time(offset, tol_pos, rho, k, beta_r))
            t = np.linspace(0.0, horizon, SAMPLES)
            phi = offset_response(rho, k, beta_r, beta, tau, t)
            theta = theta0 + cf.fadeout_response(beta / rho, k / rho, tau, t)[0]
            ok, last = self._checks(part, bounds, center, corners, phi, theta, t, beta_r, beta, tau, offset, force)
            above = np.flatnonzero(offset * np.abs(phi) > tol_pos)
            if ok and above.size and above[-1] >= t.size - SAMPLES // 4:
                ok, last = False, f"would not settle to {tol_pos:.3g} within {horizon:.4g} (tau {tau:.4g})"
            if ok:
                settle = t[min(above[-1] + 1, t.size - 1)] if above.size else 0.0
                turn_settle = cf.first_order_settle_time(beta, rho, k, profile, tol_rot)
                kind = CurlKind(beta, turn, tau, tuple(center), beta_r)
                detail = (f"every start allowed at the sensed angle stays in the {state.side(role)} half plane "
                          f"while the part turns {turn:.4g} rad (beta_r {beta_r:.4g}, beta {beta:.4g}, tau "
                          f"{tau:.4g}); the curl stretches the offset by at most {np.max(np.abs(phi)):.4f} "
                          f"(proven bound {coupling_bound(rho, k, beta_r, beta, tau):.4f})")
                return kind, float(max(settle, turn_settle)), True, detail
            tau *= 2.0
        if record_failure:
            kind = CurlKind(cf.curl_beta_for_angle(turn, k, FadeOut(tau=tau)), turn, tau, tuple(center), beta_r)
            return kind, float(cf.centering_settle_time(offset, tol_pos, rho, k, beta_r)), False, last
        return None

    @staticmethod
    def _checks(part, bounds, center, corners, phi, theta, t, beta_r, beta, tau, offset, force):
        """The half-plane check of every start at every sample, and the force bound (module docstring)."""
        z0 = corners[:, 0] + 1j * corners[:, 1]
        moved = phi[:, None] * z0[None, :]
        slack = 1e-12 * max(abs(b) for b in bounds)
        # the allowed box at every sample's angle (allowed_centroids, for all angles at once)
        rel = part.vertices_local - part.centroid
        cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
        xs = cos * rel[None, :, 0] - sin * rel[None, :, 1]
        ys = sin * rel[None, :, 0] + cos * rel[None, :, 1]
        x = moved.real + center[0]
        y = moved.imag + center[1]
        out = (x < (bounds[0] - xs.min(axis=1) - slack)[:, None]) | (x > (bounds[1] - xs.max(axis=1) + slack)[:, None]) \
            | (y < (bounds[2] - ys.min(axis=1) - slack)[:, None]) | (y > (bounds[3] - ys.max(axis=1) + slack)[:, None])
        bad = np.flatnonzero(out.any(axis=1))
        if bad.size:
            return False, f"could leave its half plane at t = {t[bad[0]]:.4g} (tau {tau:.4g})"
        if force is not None:
            g = np.clip(1.0 - np.sin(np.minimum(t / tau, math.pi / 2)), 0.0, None)
            peak = float(np.max((np.abs(phi) * offset + part.radius) * np.sqrt(beta_r ** 2 + (beta * g) ** 2)))
            if peak > force:
                return False, f"would need |f| up to {peak:.4g} > max_force {force:.6g} (tau {tau:.4g})"
        return True, ""

    def replan(self, stage: StagePlan, problem: AssemblyProblem, plan, sensed: dict) -> StagePlan:
        """Each trial's curls from its sensed angles (as the rotation planner's), the stage at least as long as
        planned (the centering runs through it)."""
        fresh = super().replan(stage, problem, plan, sensed)
        return replace(fresh, duration=np.maximum(fresh.duration, stage.duration))
