"""The seated pair in closed form: two parts at rest on each other under a field constant in time, as one body.

Conventions: ``docs/conventions.md``. Once an impact is over and the pair rests in contact (relative
speed below the slop per time unit for :data:`SEAT_STEPS` steps) while the field no longer changes in
time, the two parts move as one rigid body under the field and the per-area damping (docs/notes.md,
"Model"). :func:`seated_tail` finishes the run in closed form, and checks that it may:

1. **The body.** Mass ``M = m1 + m2`` at the mass centroid ``c_m``; moment ``I = sum(I_i + m_i |r_i|²)``,
   ``r_i = c_i - c_m``; the pair's velocity from its momentum and angular momentum (the slip the
   threshold allows is projected out). Generalized coordinates ``q = (dx, dy, phi)``: the shift of
   ``c_m`` and the turn. Damping acts per unit area on each part: ``-k S_i v(c_i)`` and ``-k J_i omega``
   (``J_i`` the polar area moment), a matrix ``D`` on ``q'``.
2. **The field, linearized.** The generalized field force ``Q(q)`` (the sum of both parts' exact
   resultants, torques taken about ``c_m``) is affine in the shift wherever no part crosses a region's line
   and smooth in the turn; ``Q(q) = Q0 + K q`` from forward differences of a slop (a slop over the radius
   in angle). The motion ``M q'' = -D q' + Q0 + K q`` is then a linear system, solved exactly by the
   matrix exponential at :data:`SEAT_SAMPLES` times up to the run's end, or, where the pair is still moving
   then, up to the time it has settled (the stage ends when the pair has settled: :func:`_settled_span`).
3. **The checks, at every sample.** (a) The model: the exact generalized force (field resultants at the
   sample's poses, damping with the turned lever arms) against the model's, their difference ``r``
   bounded in its effect on any vertex over the rest of the run (``|r| T / (k S)``, ``|r_phi| T R /
   (k J)``) by ``drift``. (b) The contact: the wrench P2 needs from P1 to move with the pair lies in the
   cone of the contact points of the last step (their normals and the two edges of each friction cone,
   non-negative least squares on forces and torques over the radius, residual at most :data:`CONE_RESIDUAL`
   of its size): contact forces can
   only push, within friction. Either failing, the engine steps on.

The tail is recorded as steps of the run (states, the exact field wrenches, and the last step's contact
points at its end), so that the verdict of the pair and the trajectories read it like any other step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

__all__ = ["SeatedTail", "seated_tail", "propagator", "SEAT_STEPS", "SEAT_SAMPLES", "CONE_RESIDUAL", "SETTLE_DOUBLINGS"]

SEAT_STEPS = 8
"""Steps in contact, at a relative speed below the slop per time unit, before the closed form is tried."""

SEAT_SAMPLES = 12
"""Samples of the closed form over the rest of the run (each checked, each recorded as a step)."""

CONE_RESIDUAL = 1e-3
"""The largest share of P2's needed contact wrench the contact cone may leave unexplained."""

SETTLE_DOUBLINGS = 8
"""A pair still moving at the stage's end is followed for up to 2^8 times the rest of the stage, until it settles."""


@dataclass(frozen=True)
class SeatedTail:
    """The closed-form rest of a run: sample ``times`` (S,), ``states`` (S, 12) and field ``wrenches`` (S, 6)."""

    times: np.ndarray
    states: np.ndarray
    wrenches: np.ndarray


def propagator(system: np.ndarray, dt: float) -> np.ndarray:
    """``exp(system dt)`` by scaling and squaring of an 18-term Taylor series.

    Written here rather than taken from ``scipy.linalg.expm`` because that calls LAPACK, whose OpenBLAS threads
    then spin for a while: a run of the contact engine measured 2.4x its CPU time after one call. With the
    scaled norm at most 1/2 the series' remainder is below 0.5^19/19! (1e-23) relative; the test compares it
    with scipy's.
    """
    a = np.asarray(system, dtype=float) * dt
    norm = float(np.abs(a).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    a = a / 2.0 ** squarings
    out = np.eye(len(a))
    term = np.eye(len(a))
    for j in range(1, 19):
        term = term @ a / j
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def _perp(r: np.ndarray) -> np.ndarray:
    return np.array([-r[1], r[0]])


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


class _Pair:
    """The two parts as one rigid body (module docstring, step 1)."""

    def __init__(self, engine, state: np.ndarray):
        self.m = np.array(engine.mass, dtype=float)
        self.inertia = np.array(engine.inertia, dtype=float)
        self.area = np.array([p.area for p in engine.parts], dtype=float)
        self.polar = self.inertia / np.array([p.density for p in engine.parts], dtype=float)
        self.k = float(engine.damping)
        s = state.reshape(2, 6)
        self.c0, self.th0 = s[:, :2].copy(), s[:, 2].copy()
        self.total = float(self.m.sum())
        self.cm = (self.m[:, None] * self.c0).sum(axis=0) / self.total
        self.r = self.c0 - self.cm
        self.moment = float(np.sum(self.inertia + self.m * np.einsum("ij,ij->i", self.r, self.r)))
        v = s[:, 3:5]
        self.V = (self.m[:, None] * v).sum(axis=0) / self.total
        self.omega = float(sum(self.inertia[i] * s[i, 5] + self.m[i] * _cross(self.r[i], v[i] - self.V)
                               for i in range(2)) / self.moment)
        self.mass_matrix = np.diag([self.total, self.total, self.moment])

    def lever(self, phi: float) -> np.ndarray:
        return self.r @ _rot(phi).T

    def damping_matrix(self, phi: float) -> np.ndarray:
        """``D`` with ``(F_x, F_y, T) = -D (V_x, V_y, omega)`` (about ``c_m``)."""
        d = np.zeros((3, 3))
        for i, r in enumerate(self.lever(phi)):
            ks = self.k * self.area[i]
            p = _perp(r)
            d[:2, :2] += ks * np.eye(2)
            d[:2, 2] += ks * p
            d[2, :2] += ks * p
            d[2, 2] += ks * float(r @ r) + self.k * self.polar[i]
        return d

    def poses(self, q: np.ndarray):
        """Each part's centroid ``(x, y)`` lists and angles at ``q``."""
        c = self.cm + q[:2] + self.lever(q[2])
        return [float(x) for x in c[:, 0]], [float(y) for y in c[:, 1]], [float(t + q[2]) for t in self.th0]

    def field_force(self, wrench_at, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The generalized field force at ``q`` and the parts' wrenches ``(F_x, F_y, T)`` stacked (6,)."""
        xs, ys, ths = self.poses(q)
        w = np.asarray(wrench_at(t, xs, ys, ths), dtype=float)
        out = np.zeros(3)
        for i, r in enumerate(self.lever(q[2])):
            f = w[3 * i:3 * i + 2]
            out[:2] += f
            out[2] += w[3 * i + 2] + _cross(r, f)
        return out, w


def _settled_span(system: np.ndarray, z0: np.ndarray, span: float, radius: float, drift: float) -> float:
    """How long the closed form runs: ``span`` (to the stage's end) where the pair has settled by then, else the
    first ``span × 2^j`` (j <= :data:`SETTLE_DOUBLINGS`) after which the model moves no vertex by more than ``drift``
    over 64 times ``span``; ``span`` where none does. (A fixed horizon, not one that grows with the doublings: a
    direction the field does not stiffen, the pair's turn about P1's centroid under a radial dock, may keep a
    residual force of 1e-9 and creep by 1e-11 per time unit for ever.)"""
    # exp(A 2L) = exp(A L)^2: one propagator, then squarings (64 span is six of them)
    step = propagator(system, span)
    horizon = step
    for _ in range(6):
        horizon = horizon @ horizon
    for j in range(SETTLE_DOUBLINGS + 1):
        length = span * 2.0 ** j
        z = step @ z0
        later = horizon @ z
        if math.hypot(later[0] - z[0], later[1] - z[1]) + radius * abs(later[2] - z[2]) <= drift:
            return length
        step = step @ step
    return span


def _cone(points: np.ndarray, normals: np.ndarray, center: np.ndarray, mu: float, radius: float) -> np.ndarray:
    """Wrenches on P2 (about ``center``) of unit forces at the contact points: the normals, then the two friction
    edges of each; the torque over ``radius`` so that the three rows share a unit (the check is then the same at
    every length scale)."""
    tangents = np.stack([-normals[:, 1], normals[:, 0]], axis=1)
    forces = np.concatenate([normals, normals + mu * tangents, normals - mu * tangents])
    levers = np.concatenate([points, points, points]) - center
    torques = (levers[:, 0] * forces[:, 1] - levers[:, 1] * forces[:, 0]) / radius
    return np.vstack([forces[:, 0], forces[:, 1], torques])


def seated_tail(engine, wrench_at, t: float, t1: float, state: np.ndarray, contacts: np.ndarray,
                drift: float) -> SeatedTail | None:
    """The rest of the run from ``t`` in closed form, to ``t1`` or past it until the pair has settled, or None where a
    check fails (module docstring).

    Parameters
    ----------
    engine
        The contact engine's space and the parts' constants (``mass``, ``inertia``, ``damping``, ``parts``,
        ``radius``, ``settings.friction``).
    wrench_at : callable
        ``wrench_at(t, xs, ys, ths)``: the field's exact ``(F_x, F_y, T)`` on each part at centroid states.
    t, t1 : float
        Now, and the run's end; the field is constant in time on ``[t, t1]``.
    state : (12,) array
        Both parts' ``(x, y, theta, vx, vy, omega)`` now.
    contacts : (K, 9) array
        The last step's rows of the contact table (step, point, normal from P1 to P2, impulse, depth, parts).
    drift : float
        What the model's error may move any vertex by over the rest of the run (length).
    """
    if not len(contacts) or t1 <= t or engine.damping <= 0.0:
        return None
    pair = _Pair(engine, np.asarray(state, dtype=float))
    q_zero = np.zeros(3)
    q0_force, _ = pair.field_force(wrench_at, t, q_zero)
    radius = max(engine.radius)
    deltas = (engine.slop, engine.slop, engine.slop / radius)
    stiffness = np.zeros((3, 3))
    for j, h in enumerate(deltas):
        dq = np.zeros(3)
        dq[j] = h
        stiffness[:, j] = (pair.field_force(wrench_at, t, dq)[0] - q0_force) / h
    m_inv = np.diag(1.0 / np.diag(pair.mass_matrix))
    d0 = pair.damping_matrix(0.0)
    system = np.zeros((7, 7))
    system[:3, 3:6] = np.eye(3)
    system[3:6, :3] = m_inv @ stiffness
    system[3:6, 3:6] = -m_inv @ d0
    system[3:6, 6] = m_inv @ q0_force
    z0 = np.r_[q_zero, pair.V, pair.omega, 1.0]
    base = [(t1 - t) / SEAT_SAMPLES] * SEAT_SAMPLES
    span = _settled_span(system, z0, t1 - t, radius, drift)
    if span > t1 - t:
        # samples up to the stage's end, and as many again up to the settled end; where a check fails beyond the
        # stage's end, the closed form still finishes the stage
        tail = _sampled(pair, system, z0, wrench_at, t, base + [(span - (t1 - t)) / SEAT_SAMPLES] * SEAT_SAMPLES,
                        t1, contacts, float(engine.settings.friction), radius, drift)
        if tail is not None:
            return tail
    return _sampled(pair, system, z0, wrench_at, t, base, t1, contacts, float(engine.settings.friction), radius,
                    drift)


def _sampled(pair: _Pair, system: np.ndarray, z0: np.ndarray, wrench_at, t: float, steps: list, t1: float,
             contacts: np.ndarray, mu: float, radius: float, drift: float) -> SeatedTail | None:
    """The closed form at the ends of ``steps`` from ``t`` (the stage's end ``t1`` among them), each sample checked
    (module docstring, step 3); None where a check fails.

    The samples' states come from one propagator per distinct interval; the checks are evaluated on all samples at
    once. The contact cone turns with the pair (its points, its normals and P2's centroid are all points of the one
    body), so it is built once in the pair's starting frame and P2's needed wrench is turned into that frame (a
    rotation: the least-squares residual is the same)."""
    times = t + np.cumsum(steps)
    times[SEAT_SAMPLES - 1] = t1
    span = float(times[-1] - t)
    kS = pair.k * pair.area.sum()
    kJ = pair.k * float(np.sum(pair.polar + pair.area * np.einsum("ij,ij->i", pair.r, pair.r)))
    advance = {h: propagator(system, h) for h in set(steps)}     # equal sample intervals: one propagator each
    z = np.empty((len(times), 7))
    state = z0
    for s, h in enumerate(steps):
        state = advance[h] @ state
        z[s] = state
    q, qd = z[:, :3], z[:, 3:6]
    qdd = z @ system[3:6].T
    phi = q[:, 2]
    cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
    levers = np.stack([cos * pair.r[:, 0] - sin * pair.r[:, 1], sin * pair.r[:, 0] + cos * pair.r[:, 1]], axis=-1)
    perps = np.stack([-levers[..., 1], levers[..., 0]], axis=-1)                 # (S, 2 parts, 2)
    centroids = pair.cm + q[:, None, :2] + levers
    angles = pair.th0[None, :] + phi[:, None]
    wrenches = np.array([wrench_at(float(ts), centroids[s, :, 0].tolist(), centroids[s, :, 1].tolist(),
                                   angles[s].tolist()) for s, ts in enumerate(times)], dtype=float)
    forces = wrenches.reshape(-1, 2, 3)
    # (a) the model: exact generalized force (field about c_m, damping with the turned lever arms) against M q''
    velocities = qd[:, None, :2] + qd[:, None, 2:3] * perps                       # each centroid's velocity
    ks = pair.k * pair.area
    exact_xy = forces[..., :2].sum(axis=1) - (ks[None, :, None] * velocities).sum(axis=1)
    exact_t = (forces[..., 2].sum(axis=1)
               + (levers[..., 0] * forces[..., 1] - levers[..., 1] * forces[..., 0]).sum(axis=1)
               - (ks[None, :] * (perps * velocities).sum(axis=-1)).sum(axis=1) - pair.k * pair.polar.sum() * qd[:, 2])
    residual_xy = pair.total * qdd[:, :2] - exact_xy
    residual_t = pair.moment * qdd[:, 2] - exact_t
    if (np.any(np.hypot(residual_xy[:, 0], residual_xy[:, 1]) * span / kS > drift)
            or np.any(np.abs(residual_t) * span * radius / kJ > drift)):
        return None
    # (b) the contact: the wrench P2 needs from P1 to move with the pair, about P2's centroid, in the pair's
    # starting frame
    a2 = qdd[:, :2] + qdd[:, 2:3] * perps[:, 1] - qd[:, 2:3] ** 2 * levers[:, 1]
    need_world = pair.m[1] * a2 - wrenches[:, 3:5] + ks[1] * velocities[:, 1]
    need = np.column_stack([cos[:, 0] * need_world[:, 0] + sin[:, 0] * need_world[:, 1],
                            -sin[:, 0] * need_world[:, 0] + cos[:, 0] * need_world[:, 1],
                            (pair.inertia[1] * qdd[:, 2] - wrenches[:, 5]
                             + pair.k * pair.polar[1] * qd[:, 2]) / radius])
    cone = _cone(contacts[:, 1:3], contacts[:, 3:5], pair.c0[1], mu, radius)
    for row in need:
        _, unexplained = nnls(cone, row)
        if unexplained > CONE_RESIDUAL * float(np.linalg.norm(row)) + 1e-300:
            return None
    states = np.empty((len(times), 12))
    for i in range(2):
        states[:, 6 * i:6 * i + 2] = centroids[:, i]
        states[:, 6 * i + 2] = angles[:, i]
        states[:, 6 * i + 3:6 * i + 5] = velocities[:, i]
        states[:, 6 * i + 5] = qd[:, 2]
    return SeatedTail(times, states, wrenches)
