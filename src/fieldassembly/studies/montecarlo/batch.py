"""The batch engine: N trials of a full plan at once, both parts, all stages.

Conventions: ``docs/conventions.md``. The engine is exact, not a fixed-step approximation:

* While a part lies wholly inside its half plane, every field of the plan is affine there and its
  resultant is exact (NOTES.md): the torque of a radial field or a push is zero, that of a curl is
  ``beta g(t) I_z / rho`` wherever the part is. The angle then follows the closed-form first-order
  response (eq. 12 and its generalization), and the centroid a linear ODE:

  - radial field or hold: a damped oscillator per axis (eq. 8, corrected in NOTES.md), in closed form;
  - push: the closed-form FadeOut response along the push direction (eq. 17);
  - no field: free exponential decay;
  - curl (with or without the radial hold): with the offset as a complex number z = (x - ox) + i (y - oy),
    ``z'' = -a z' - (beta_r/rho) z + i (beta g(t)/rho) z`` (the off-centre drift of NOTES.md). Only
    during the curl's short active phase is this integrated, by classical RK4 with 256 steps
    vectorized over trials (error far below 1e-12 for the offsets a centered part has); after
    it the closed-form oscillator takes over.

* Every stage is sampled along the closed forms to find parts crossing the dividing line. A trial
  in which a part comes near the line while a field acts — where the resultant would be a partial,
  straddling one — is run instead by the per-trial exact engine (:func:`fieldassembly.assembly.execution.execute`,
  which clips the part at the boundary), so straddling parts get the exact regional resultants too.
  Crossings while every field is off (the inserting part coasting home after the final push) need
  no resultant and stay in the batch.

* Overlaps can only happen once the inserting part has crossed into the other half plane; they are
  measured with shapely's vectorized intersection at samples of the final push.

Everything is vectorized with numpy over the trials of a chunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from fieldassembly.assembly.execution import execute, final_contact_code
from fieldassembly.assembly.judge import (
    FAILURE_CAUSES,
    NO_CONTACT,
    PAIR_STATES,
    AssemblyErrorsBatch,
    assembly_errors_batch,
    judge,
)
from fieldassembly.assembly.planning import AssemblyPlan
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.hybrid import handover_margin
from fieldassembly.studies.montecarlo.sampling import TrialSet, actuated_plan, stage_arrays, trial_plan, trial_problem

__all__ = ["BatchResult", "run_batch", "seen_from_target", "centroids_of", "RK_STEPS"]

RK_STEPS = 256
SAMPLES = 256


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Outcomes of a block of trials, as arrays of length N.

    Attributes
    ----------
    index : trial indices
    final_poses : role -> (N, 3) frame poses at the end of the plan
    push_start : (N, 3) P1's frame pose at the start of the final horizontal push
    errors : AssemblyErrorsBatch
        Final errors (see :func:`fieldassembly.assembly.judge.assembly_errors_batch`)
    success : (N,) bool
    cause : (N,) int, index into :data:`fieldassembly.assembly.execution.FAILURE_CAUSES` or -1
    violated, overlapped : (N,) bool
    overlap_area : (N,) largest overlap area seen
    exact : (N,) bool, True where a part neared the dividing line under a field, so the trial needs the
        exact per-trial engine (which ran it unless ``exact_fallback=False``)
    contact : (N,) bool, True where the contact engine ran (the parts came within the handover margin)
    pair : (N,) int, the pair's final state, index into :data:`fieldassembly.assembly.judge.PAIR_STATES`
    penetration : (N,) deepest contact (length; 0 without contact)
    first_contact : (N,) time of the first contact on the final push's clock (nan: none)
    """

    index: np.ndarray
    final_poses: dict
    push_start: np.ndarray
    errors: AssemblyErrorsBatch
    success: np.ndarray
    cause: np.ndarray
    violated: np.ndarray
    overlapped: np.ndarray
    overlap_area: np.ndarray
    exact: np.ndarray
    contact: np.ndarray
    pair: np.ndarray
    penetration: np.ndarray
    first_contact: np.ndarray

    def __len__(self) -> int:
        return len(self.index)

    def failure_names(self) -> list[str | None]:
        return [None if c < 0 else FAILURE_CAUSES[c] for c in self.cause]

    def pair_names(self) -> list[str]:
        return [PAIR_STATES[int(c)] for c in self.pair]


class _PartState:
    """Centroid position/velocity and angle/rate of one part over N trials."""

    def __init__(self, c: np.ndarray, theta: np.ndarray):
        self.c = c.copy()
        self.v = np.zeros_like(c)
        self.th = theta.copy()
        self.om = np.zeros_like(theta)


def _angle(th0: np.ndarray, om0: np.ndarray, kind: str, p: dict, a: np.ndarray, rho: float, t: np.ndarray):
    """Angle and rate at times t (N, M) since the stage start, from (th0, om0)."""
    d0, r0 = cf.decay_response(om0[:, None], a[:, None], t)
    th = th0[:, None] + d0
    om = r0
    if kind.startswith("curl"):
        disp, rate = cf.fadeout_response(_col(p["beta"]) / rho, a[:, None], p["tau"], t)
        th = th + disp
        om = om + rate
    return th, om


def _col(value) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    return value[:, None] if value.ndim == 1 else value


def _translation_closed(state_c, state_v, kind: str, p: dict, a, rho: float, t):
    """Centroid (N, M, 2) and velocity for the kinds with a closed form (not the curl)."""
    a2 = a[:, None]
    if kind in ("radial", "radial hold"):
        o = np.asarray(p["center"], dtype=float)
        w_sq = _col(p["beta_r"]) / rho
        out_c, out_v = [], []
        for axis in (0, 1):
            x, v = cf.oscillator_response((state_c[:, axis] - o[axis])[:, None], state_v[:, axis][:, None], a2,
                                          w_sq, t)
            out_c.append(x + o[axis])
            out_v.append(v)
        return np.stack(out_c, -1), np.stack(out_v, -1)
    if kind == "push + radial hold":
        return _push_then_radial(state_c, state_v, p, a, rho, t, float(p["hold_start"]), p["beta_r"], p["center"])
    if kind == "push + dock":
        # P1 wholly inside the corridor feels the dock as a plain radial field (planning.seating)
        return _push_then_radial(state_c, state_v, p, a, rho, t, float(p["dock_start"]), p["beta_dock"],
                                 p["dock_center"])
    disp0, vel0 = cf.decay_response(state_v[:, None, :], a2[..., None], t[..., None])
    c = state_c[:, None, :] + disp0
    v = vel0
    if kind in ("push", "push + dock"):
        n = np.array([math.cos(p["angle"]), math.sin(p["angle"])])
        d, r = cf.fadeout_response(_col(p["gamma"]) / rho, a2, p["tau"], t)
        c = c + d[..., None] * n
        v = v + r[..., None] * n
    return c, v


def _push_then_radial(state_c, state_v, p: dict, a, rho: float, t, t_switch: float, beta, center):
    """The push (its FadeOut over by ``t_switch``), then a radial field's oscillator from the state there."""
    c_push, v_push = _translation_closed(state_c, state_v, "push", p, a, rho, np.minimum(t, t_switch))
    c_sw, v_sw = _translation_closed(state_c, state_v, "push", p, a, rho, np.full((len(a), 1), t_switch))
    radial = {"center": center, "beta_r": beta}
    c_r, v_r = _translation_closed(c_sw[:, 0], v_sw[:, 0], "radial", radial, a, rho, np.maximum(t - t_switch, 0.0))
    after = (t > t_switch)[..., None]
    return np.where(after, c_r, c_push), np.where(after, v_r, v_push)


def _curl_translation(state: _PartState, p: dict, kind: str, a: np.ndarray, rho: float, T: np.ndarray):
    """Integrate the complex offset through the curl's active phase (RK4), then close it.

    Returns sample times (N, K), centroids and velocities (N, K, 2); the last sample is the stage end.
    """
    o = np.asarray(p["center"], dtype=float)
    beta = np.asarray(p["beta"], dtype=float) * np.ones_like(a)
    w_sq = (np.asarray(p["beta_r"], dtype=float) * np.ones_like(a) / rho) if kind == "curl + radial hold" \
        else np.zeros_like(a)
    tau = float(p["tau"])
    t_active = np.minimum(T, tau * math.pi / 2)
    h = t_active / RK_STEPS
    z = (state.c[:, 0] - o[0]) + 1j * (state.c[:, 1] - o[1])
    u = state.v[:, 0] + 1j * state.v[:, 1]
    coef = 1j * beta / rho

    def accel(s, z_, u_):
        g = 1.0 - np.sin(np.clip(s / tau, 0.0, math.pi / 2))
        return -a * u_ - w_sq * z_ + coef * g * z_

    keep = max(1, RK_STEPS // 64)
    times, zs, us = [np.zeros_like(a)], [z.copy()], [u.copy()]
    s = np.zeros_like(a)
    for step in range(RK_STEPS):
        k1z, k1u = u, accel(s, z, u)
        k2z, k2u = u + 0.5 * h * k1u, accel(s + 0.5 * h, z + 0.5 * h * k1z, u + 0.5 * h * k1u)
        k3z, k3u = u + 0.5 * h * k2u, accel(s + 0.5 * h, z + 0.5 * h * k2z, u + 0.5 * h * k2u)
        k4z, k4u = u + h * k3u, accel(s + h, z + h * k3z, u + h * k3u)
        z = z + h / 6.0 * (k1z + 2 * k2z + 2 * k3z + k4z)
        u = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
        s = s + h
        if (step + 1) % keep == 0:
            times.append(s.copy())
            zs.append(z.copy())
            us.append(u.copy())
    rest = np.maximum(T - t_active, 0.0)
    t_after = rest[:, None] * np.linspace(0.0, 1.0, SAMPLES)[None, 1:]
    xr, vr = cf.oscillator_response(z.real[:, None], u.real[:, None], a[:, None], w_sq[:, None], t_after)
    xi, vi = cf.oscillator_response(z.imag[:, None], u.imag[:, None], a[:, None], w_sq[:, None], t_after)
    t_all = np.concatenate([np.stack(times, -1), t_active[:, None] + t_after], axis=1)
    z_all = np.concatenate([np.stack(zs, -1), xr + 1j * xi], axis=1)
    u_all = np.concatenate([np.stack(us, -1), vr + 1j * vi], axis=1)
    c_samples = np.stack([z_all.real + o[0], z_all.imag + o[1]], axis=-1)
    v_samples = np.stack([u_all.real, u_all.imag], axis=-1)
    return t_all, c_samples, v_samples


def _rows(p: dict, rows: np.ndarray) -> dict:
    return {k: (v[rows] if isinstance(v, np.ndarray) and v.ndim == 1 else v) for k, v in p.items()}


def _line_bound(part, side: str, t_s, c_s, th_s, om_s, v_s):
    """Depth of the shell over the dividing line at samples, and an upper bound between samples.

    Depth > 0 means some vertex is over the line. Between two samples the extreme x departs from
    the chord by at most dt²/8 times its largest acceleration (estimated from the sampled rates and
    doubled for safety), plus the turn of the vertices, R |dtheta|.
    """
    sign = 1.0 if side == "left" else -1.0
    depth = sign * _shell_x(part, c_s, th_s, side)
    radius = part.radius
    dt = np.diff(t_s, axis=1)
    acc = (np.hypot(*np.moveaxis(np.diff(v_s, axis=1), -1, 0)) + radius * np.abs(np.diff(om_s, axis=1))) / \
        np.maximum(dt, 1e-300) + radius * np.maximum(om_s[:, 1:] ** 2, om_s[:, :-1] ** 2)
    slack = dt * dt / 8.0 * 2.0 * acc + radius * np.abs(np.diff(th_s, axis=1)) + 1e-9 * radius
    upper = np.maximum(depth[:, 1:], depth[:, :-1]) + slack
    return depth, upper


def _field_active(kind: str, p: dict, t: np.ndarray) -> np.ndarray:
    """Where a half plane's field acts in a way that depends on the half plane (a straddling part's
    resultant is then partial). The seating dock does not count: it is the same field on both sides
    of the dividing line (the corridor's radial field), so a part crossing the line inside it feels it whole."""
    if kind in ("none", "dock"):
        return np.zeros(t.shape, dtype=bool)
    if kind in ("push", "curl", "push + dock"):
        return t <= float(p["tau"]) * math.pi / 2
    return np.ones(t.shape, dtype=bool)


def _shell_x(part, c: np.ndarray, th: np.ndarray, side: str) -> np.ndarray:
    """Extreme x of the shell toward the dividing line: max for the left part, min for the right one."""
    rel = part.vertices_local - part.centroid
    x = c[..., 0, None] + np.cos(th)[..., None] * rel[:, 0] - np.sin(th)[..., None] * rel[:, 1]
    return x.max(axis=-1) if side == "left" else x.min(axis=-1)


def _polygons(part, poses: np.ndarray):
    """shapely polygons of a part at (N, 3) frame poses (shells and holes), vectorized."""
    cos, sin = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]

    def place(ring):
        x = poses[:, :1] + cos * ring[:, 0] - sin * ring[:, 1]
        y = poses[:, 1:2] + sin * ring[:, 0] + cos * ring[:, 1]
        return np.stack([x, y], axis=-1)

    shells = shapely.linearrings(place(part.vertices_local))
    holes = [shapely.linearrings(place(h)) for h in part.holes_local]
    if not holes:
        return shapely.polygons(shells)
    return shapely.polygons(shells, holes=np.stack(holes, axis=1))


def _moved(c_s: np.ndarray, th_s: np.ndarray, step: float, turn: float) -> np.ndarray:
    """Mask of samples (N, M) at least ``step`` (or ``turn`` rad) from the previous kept one, plus the last."""
    n, m = th_s.shape
    keep = np.zeros((n, m), dtype=bool)
    keep[:, 0] = keep[:, -1] = True
    ref_c, ref_th = c_s[:, 0].copy(), th_s[:, 0].copy()
    for j in range(1, m - 1):
        far = (np.hypot(*(c_s[:, j] - ref_c).T) >= step) | (np.abs(th_s[:, j] - ref_th) >= turn)
        keep[:, j] = far
        ref_c[far] = c_s[far, j]
        ref_th[far] = th_s[far, j]
    return keep


def _overlap_areas(part1, part2, poses1: np.ndarray, poses2: np.ndarray) -> np.ndarray:
    """Overlap areas of part1 and part2 at K pairs of frame poses (K, 3), vectorized.

    P1 is placed in P2's own frame so one prepared P2 serves every sample; bounding boxes and the
    prepared ``intersects`` / ``touches`` predicates leave only true interior overlaps to measure.
    """
    rel_theta = poses1[:, 2] - poses2[:, 2]
    d = poses1[:, :2] - poses2[:, :2]
    cos2, sin2 = np.cos(poses2[:, 2]), np.sin(poses2[:, 2])
    rel = np.stack([cos2 * d[:, 0] + sin2 * d[:, 1], -sin2 * d[:, 0] + cos2 * d[:, 1], rel_theta], axis=-1)
    p2 = shapely.Polygon(part2.vertices_local, list(part2.holes_local))
    shapely.prepare(p2)
    xmin, ymin, xmax, ymax = p2.bounds
    v = part1.vertices_local
    cos, sin = np.cos(rel[:, 2])[:, None], np.sin(rel[:, 2])[:, None]
    x = rel[:, :1] + cos * v[:, 0] - sin * v[:, 1]
    y = rel[:, 1:2] + sin * v[:, 0] + cos * v[:, 1]
    areas = np.zeros(len(rel))
    cand = np.flatnonzero((x.max(1) > xmin) & (x.min(1) < xmax) & (y.max(1) > ymin) & (y.min(1) < ymax))
    if cand.size == 0:
        return areas
    polys = _polygons(part1, rel[cand])
    hit = shapely.intersects(p2, polys) & ~shapely.touches(p2, polys)
    idx = cand[hit]
    if idx.size:
        areas[idx] = shapely.area(shapely.intersection(p2, polys[hit]))
    return areas


def centroids_of(part, poses: np.ndarray) -> np.ndarray:
    """World centroids (N, 2) of a part at (N, 3) frame poses."""
    cx, cy = part.centroid
    cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.stack([poses[:, 0] + cos * cx - sin * cy, poses[:, 1] + sin * cx + cos * cy], axis=-1)


def seen_from_target(plan: AssemblyPlan, c1: np.ndarray, c2: np.ndarray, th2: np.ndarray, part2,
                      frames: bool = False) -> np.ndarray:
    """P1 centroids (N, M, 2) as P2 sees them, placed in the world with P2 at its assembled pose.

    ``c2, th2`` are P2's centroid and angle at the same samples (or its frame origin with
    ``frames=True``).
    """
    target = plan.targets["inserted"]
    cos, sin = np.cos(th2), np.sin(th2)
    if frames:
        origin = c2
    else:
        cx, cy = part2.centroid
        origin = np.stack([c2[..., 0] - (cos * cx - sin * cy), c2[..., 1] - (sin * cx + cos * cy)], axis=-1)
    d = c1 - origin
    local = np.stack([cos * d[..., 0] + sin * d[..., 1], -sin * d[..., 0] + cos * d[..., 1]], axis=-1)
    return target.to_world(local)


def _frame_poses(part, c: np.ndarray, th: np.ndarray) -> np.ndarray:
    cx, cy = part.centroid
    cos, sin = np.cos(th), np.sin(th)
    return np.stack([c[..., 0] - (cos * cx - sin * cy), c[..., 1] - (sin * cx + cos * cy), th], axis=-1)


def _stage_active(spec, t: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Whether any field of the stage acts at times t (per trial rows)."""
    out = np.zeros(t.shape, dtype=bool)
    for kind, params in spec.fields.values():
        out |= _field_active(kind, params if rows is None else _rows(params, rows), t)
    return out


def run_batch(problem: AssemblyProblem, plan: AssemblyPlan, trials: TrialSet, exact_fallback: bool = True,
              force_exact: bool = False, actuator_pitch: float | None = None) -> BatchResult:
    """Simulate a block of trials of ``plan`` (see the module docstring).

    Parameters
    ----------
    problem, plan : the nominal problem and plan
    trials : TrialSet
        The trials' draws (:func:`fieldassembly.studies.montecarlo.sampling.draw_trials`).
    exact_fallback : bool
        Run trials whose parts straddle the dividing line under a field with the exact per-trial
        engine (default). With False they are only flagged in ``exact`` and their results are the
        closed forms', which ignore the partial resultant.
    force_exact : bool
        Run every trial with the per-trial exact engine (for checks).
    actuator_pitch : float, optional
        Realize the fields by discrete actuator arrays of this pitch (:func:`actuated_plan`). Their
        per-cell forces have no closed-form motion, so every trial runs on the exact engine.


    With a contact model (``problem.contact``) the closed forms run into the final push as far as the
    parts are certain to stay farther apart than the hybrid engine's handover margin
    (:func:`_handover_index`); from the closed-form state at that sample the trial continues on the
    per-trial engine (:func:`fieldassembly.assembly.execution.execute` with ``start_stage`` and ``start_time``),
    which simulates the contact. A seated plan (a dock in the final push,
    :mod:`fieldassembly.assembly.planning.seating`) hands every trial over.
    """
    force_exact = force_exact or actuator_pitch is not None
    n = len(trials)
    arrays = stage_arrays(plan, problem, trials)
    sides = {r: problem.side_of(r) for r in ROLES}
    parts = {r: problem.part(r) for r in ROLES}
    rho = {r: parts[r].density for r in ROLES}
    a = {r: trials.damping / rho[r] for r in ROLES}
    states = {r: _PartState(trials.centroid[r], trials.theta[r]) for r in ROLES}
    needs_exact = np.full(n, bool(force_exact))
    violated = np.zeros(n, dtype=bool)
    overlap_area = np.zeros(n)
    push_start = np.zeros((n, 3))
    tol_overlap = problem.tolerance.overlap * min(parts["inserting"].area, parts["inserted"].area)
    never = np.iinfo(int).max
    first_overlap = np.full(n, never)
    contact = problem.contact is not None
    handover = np.zeros(n, dtype=bool)
    margin = handover_margin(*(parts[r] for r in ROLES))
    unit = np.linspace(0.0, 1.0, SAMPLES)[None, :]
    final_push = plan.final_push_index
    final_starts = {}
    final_over = {}
    hand_time = np.zeros(n)
    for s_index, spec in enumerate(arrays):
        T = spec.duration
        crossing = spec.crossing_after is not None
        if s_index == final_push:
            push_start = _frame_poses(parts["inserting"], states["inserting"].c, states["inserting"].th)
        samples = {}
        starts = {}
        for role in ROLES:
            kind, p = spec.fields[sides[role]]
            st = states[role]
            starts[role] = (st.c.copy(), st.v.copy(), st.th.copy(), st.om.copy())
            if kind.startswith("curl"):
                t_s, c_s, v_s = _curl_translation(st, p, kind, a[role], rho[role], T)
            else:
                t_s = T[:, None] * unit
                c_s, v_s = _translation_closed(st.c, st.v, kind, p, a[role], rho[role], t_s)
            th_s, om_s = _angle(st.th, st.om, kind, p, a[role], rho[role], t_s)
            samples[role] = (t_s, c_s, th_s, om_s, v_s)
            st.c, st.v, st.th, st.om = c_s[:, -1].copy(), v_s[:, -1].copy(), th_s[:, -1].copy(), om_s[:, -1].copy()

        for role in ROLES:
            t_s, c_s, th_s, om_s, v_s = samples[role]
            kind, p = spec.fields[sides[role]]
            radius = parts[role].radius
            depth, upper = _line_bound(parts[role], sides[role], t_s, c_s, th_s, om_s, v_s)
            active = _stage_active(spec, t_s)
            near = np.concatenate([upper > 0, depth[:, -1:] > 0], axis=1)
            flagged = np.flatnonzero(np.any(near & active, axis=1))
            if flagged.size and not kind.startswith("curl"):
                # refine: re-evaluate the closed forms of the flagged trials on finer grids
                c0, v0, th0, om0 = (x[flagged] for x in starts[role])
                pr, ar = _rows(p, flagged), a[role][flagged]
                for m in (SAMPLES * 16, SAMPLES * 128):
                    t_f = T[flagged, None] * np.linspace(0.0, 1.0, m)[None, :]
                    c_f, v_f = _translation_closed(c0, v0, kind, pr, ar, rho[role], t_f)
                    th_f, om_f = _angle(th0, om0, kind, pr, ar, rho[role], t_f)
                    d_f, u_f = _line_bound(parts[role], sides[role], t_f, c_f, th_f, om_f, v_f)
                    near_f = np.concatenate([u_f > 0, d_f[:, -1:] > 0], axis=1)
                    keep = np.any(near_f & _stage_active(spec, t_f, flagged), axis=1)
                    flagged, c0, v0, th0, om0, ar = (x[keep] for x in (flagged, c0, v0, th0, om0, ar))
                    pr = _rows(pr, np.flatnonzero(keep))
                    if not flagged.size:
                        break
            needs_exact[flagged] = True
            over = depth > 1e-9 * max(1.0, radius)
            if role == "inserting" and crossing:
                over &= t_s < spec.crossing_after
            if s_index == final_push and contact:
                final_over[role] = over
            else:
                violated |= np.any(over, axis=1)
            if role == "inserting" and s_index == final_push and not contact:
                # the overlap can only change where the part has moved: keep the samples that are
                # a hundredth of its radius (or a milliradian) past the last kept one, and the end
                crossed = depth > 0.0
                crossed &= _moved(c_s, th_s, 0.01 * radius, 1e-3)
                rows, cols = np.nonzero(crossed)
                if rows.size:
                    p1_poses = _frame_poses(parts["inserting"], c_s[rows, cols], th_s[rows, cols])
                    _, c2_s, th2_s = samples["inserted"][:3]
                    p2_poses = _frame_poses(parts["inserted"], c2_s[rows, cols], th2_s[rows, cols])
                    area = _overlap_areas(parts["inserting"], parts["inserted"], p1_poses, p2_poses)
                    np.maximum.at(overlap_area, rows, area)
                    hit = area > tol_overlap
                    np.minimum.at(first_overlap, rows[hit], cols[hit])
        if s_index == final_push and contact:
            hand_index = _handover_index(parts, samples, margin, spec.fields[sides["inserting"]], plan)
            handover = hand_index >= 0
            cols = np.where(handover, hand_index, SAMPLES - 1)
            for role in ROLES:
                upto = np.arange(SAMPLES)[None, :] <= cols[:, None]
                violated |= np.any(final_over[role] & upto, axis=1)
                t_s, c_s, th_s, om_s, v_s = samples[role]
                rows = np.arange(n)
                final_starts[role] = (c_s[rows, cols], v_s[rows, cols], th_s[rows, cols], om_s[rows, cols])
            hand_time = samples["inserting"][0][np.arange(n), cols]
    final = {r: _frame_poses(parts[r], states[r].c, states[r].th) for r in ROLES}
    exact = needs_exact & (exact_fallback or force_exact)
    penetration = np.zeros(n)
    first_contact = np.full(n, np.nan)
    code = np.full(n, NO_CONTACT)

    def record(row: int, result) -> None:
        for r in ROLES:
            final[r][row] = result.final_poses[r].as_array()
        overlap_area[row] = result.overlap.max_area if result.overlap else 0.0
        summary = result.contact
        if summary is not None:
            penetration[row] = summary.max_penetration
            if summary.first_stage == plan.stages[final_push].name:
                first_contact[row] = summary.first_time
            code[row] = final_contact_code(result.stages[-1].trajectory)

    for row in np.flatnonzero(exact):
        row_plan = trial_plan(plan, problem, trials, int(row), arrays)
        if actuator_pitch is not None:
            row_plan = actuated_plan(row_plan, problem, actuator_pitch)
        result = execute(trial_problem(problem, trials, int(row)), row_plan)
        record(int(row), result)
        push_start[row] = result.stages[final_push - 1].end_poses[Role.INSERTING].as_array()
        violated[row] = bool(result.violations)
    handover &= ~exact
    for row in np.flatnonzero(handover):
        row_plan = trial_plan(plan, problem, trials, int(row), arrays)
        poses = {r: parts[r].pose_from_centroid(final_starts[r][0][row], float(final_starts[r][2][row])) for r in ROLES}
        velocities = {r: np.array([*final_starts[r][1][row], final_starts[r][3][row]]) for r in ROLES}
        result = execute(trial_problem(problem, trials, int(row)), row_plan, initial_poses=poses,
                         initial_velocities=velocities, start_stage=final_push, start_time=float(hand_time[row]))
        record(int(row), result)
        violated[row] = violated[row] or bool(result.violations)
    overlapped = overlap_area > tol_overlap
    errors = assembly_errors_batch(problem, final["inserting"], final["inserted"])
    verdict = judge(problem, violated, overlapped, errors.position, errors.orientation, penetration, code)
    success, cause = np.atleast_1d(verdict.success), np.atleast_1d(verdict.cause)
    pair = np.atleast_1d(verdict.pair) * np.ones(n, dtype=int)
    return BatchResult(trials.index.copy(), final, push_start, errors, success, cause, violated, overlapped,
                       overlap_area, needs_exact, exact | handover if contact else np.zeros(n, dtype=bool),
                       pair, penetration, first_contact)


def _handover_index(parts: dict, samples: dict, margin: float, p1_field: tuple, plan: AssemblyPlan) -> np.ndarray:
    """Per trial, the sample of the final push after which the parts may come within ``margin`` (-1: never).

    Over the interval between two samples every vertex of either part travels at most ``L``: the chord
    plus ``dt`` times 1.25 times the larger of the two sampled vertex speeds (the 1.25 covers the
    curvature of the closed-form path). The distance between the parts is 1-Lipschitz in that travel,
    so over the interval it stays above ``(d_a + d_b - L) / 2``, with ``d_a``, ``d_b`` lower bounds of
    the distance at its two ends. The bounds are first the cheap ones (centroid distance minus both
    radii); where an interval is not cleared by them, the polygon distances at its ends are taken. The
    first interval not cleared is where the trial is handed over, at its first sample.

    With a seating dock, the closed form (a plain radial field) holds only while P1 lies wholly inside
    the corridor and P2 wholly outside it: a trial whose P1 leaves the planned line, or whose P2 its
    pose, by more than half the corridor's pad and clearance hands over at the dock's start.
    """
    r1, r2 = parts["inserting"].radius, parts["inserted"].radius
    t1, c1, th1, om1, v1 = samples["inserting"]
    _, c2, th2, om2, v2 = samples["inserted"]
    n, m = th1.shape
    dt = np.diff(t1, axis=1)
    speed = (np.hypot(*np.moveaxis(v1, -1, 0)) + r1 * np.abs(om1) + np.hypot(*np.moveaxis(v2, -1, 0))
             + r2 * np.abs(om2))
    chord = (np.hypot(*np.moveaxis(np.diff(c1, axis=1), -1, 0)) + r1 * np.abs(np.diff(th1, axis=1))
             + np.hypot(*np.moveaxis(np.diff(c2, axis=1), -1, 0)) + r2 * np.abs(np.diff(th2, axis=1)))
    travel = chord + 1.25 * dt * np.maximum(speed[:, 1:], speed[:, :-1])
    lower = np.hypot(*np.moveaxis(c1 - c2, -1, 0)) - r1 - r2

    def not_cleared(bound: np.ndarray) -> np.ndarray:
        return 0.5 * (bound[:, :-1] + bound[:, 1:] - travel) <= margin

    open_intervals = not_cleared(lower)
    ends = np.zeros((n, m), dtype=bool)
    ends[:, :-1] |= open_intervals
    ends[:, 1:] |= open_intervals
    rows, cols = np.nonzero(ends)
    if rows.size:
        p1 = _frame_poses(parts["inserting"], c1[rows, cols], th1[rows, cols])
        p2 = _frame_poses(parts["inserted"], c2[rows, cols], th2[rows, cols])
        lower[rows, cols] = _distances(parts["inserting"], parts["inserted"], p1, p2)
    open_intervals = not_cleared(lower)
    out = np.where(open_intervals.any(axis=1), open_intervals.argmax(axis=1), -1)
    kind, p = p1_field
    if kind == "push + dock":
        start = float(p["dock_start"])
        goal = np.asarray(p["dock_center"], dtype=float)
        n_vec = np.array([math.cos(p["angle"]), math.sin(p["angle"])])
        lateral = np.abs((c1 - goal) @ np.array([-n_vec[1], n_vec[0]]))
        theta1 = plan.targets["inserting"].theta
        pose2 = plan.targets["inserted"]
        c2_goal = parts["inserted"].centroid_world(pose2)
        off1 = lateral + r1 * np.abs(th1 - theta1)
        off2 = np.hypot(*np.moveaxis(c2 - c2_goal, -1, 0)) + r2 * np.abs(th2 - pose2.theta)
        bad = (t1 >= start) & ((off1 > 0.5 * float(p["pad"])) | (off2 > 0.5 * float(p["clearance"])))
        if out.size:
            bad &= (np.arange(m)[None, :] <= np.where(out >= 0, out, m - 1)[:, None])
        leave = bad.any(axis=1)
        if leave.any():
            at_start = np.argmax(t1 >= start, axis=1)
            out[leave] = np.maximum(at_start[leave] - 1, 0)
    return out


def _distances(part1, part2, poses1: np.ndarray, poses2: np.ndarray) -> np.ndarray:
    """Distances between part1 and part2 at K pairs of frame poses (K, 3), vectorized (shapely)."""
    return shapely.distance(_polygons(part1, poses1), _polygons(part2, poses2))
