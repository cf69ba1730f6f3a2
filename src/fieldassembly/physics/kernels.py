"""Compiled loops (numba) for the batch engine's closed forms, where numpy's per-call overhead dominates.

Conventions: ``docs/conventions.md``. ``benchmarks/speed.py`` measures them against the numpy code they
replace: the curl's off-centre drift (an RK4 recurrence of :data:`~fieldassembly.assembly.planning.kinds.RK_STEPS`
steps) cost 44 % of a contact-free closed-loop Monte Carlo trial as 30 numpy calls per step on arrays of one
chunk's trials, and the closed forms of :mod:`fieldassembly.physics.closed_form` on the batch engine's sample grids
(a chunk's trials times 256 samples) most of the rest, as a dozen temporaries each. Each kernel here is the same
arithmetic, in the same order, one element at a time; the tests compare it with the numpy code
(``tests/test_kernels.py``). The batch engine's field kinds call these; the planners call the numpy closed forms.

numba compiles a kernel at its first call in a process and caches the machine code beside this module
(``cache=True``; where that directory is not writable, numba uses the user's cache directory): the first
process on a machine pays about 4 s for all of them, every later one about 0.5 s to import numba and load them.
numba is imported only when a kernel is first called, so the planner and the command line start without it.

Every kernel runs with stopping signals held (:func:`~fieldassembly.interrupts.deferred_signals`): numba's import
and its compiler call back into Python from C (llvmlite's object-cache callback, even when the kernels come from
the cache), and a KeyboardInterrupt raised there is printed as "Exception ignored" and lost. A signal is acted on
when the kernel returns: within its import and load (about 0.5 s) or a chunk's loop (milliseconds).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from fieldassembly.interrupts import deferred_signals, run_held

__all__ = ["load", "curl_drift", "moved_mask", "overlap_areas", "fadeout_response", "decay_response",
           "oscillator_response", "shared_rows"]


def load() -> None:
    """Import numba and build every kernel (the element-wise ones compiled or loaded from the cache), stopping signals
    held: about 1.3 s on a warm machine, which a Monte Carlo run spends before it writes anything
    (:mod:`fieldassembly.app.jobs.montecarlo`), so that a signal during its trials waits for one kernel call at most."""
    from fieldassembly.physics import polygon_kernels

    with deferred_signals():
        for factory in (_curl_drift_kernel, _moved_kernel, _elementwise, _overlap_kernel, _line_bound_kernel,
                        _combine_kernel, polygon_kernels._distance_kernel, polygon_kernels.affine_plan_kernel):
            factory()


_run = run_held


@functools.cache
def _curl_drift_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(z0, u0, a, w_sq, coef, tau, h, steps, keep, t_out, z_out, u_out):  # pragma: no cover - compiled
        half_pi = math.pi / 2.0
        for i in range(z0.shape[0]):
            z, u = z0[i], u0[i]
            ai, wi, ci, hi = a[i], w_sq[i], coef[i], h[i]
            half_h, sixth_h = 0.5 * hi, hi / 6.0
            start = 0.0
            s_start = ci * (1.0 - math.sin(min(max(start / tau, 0.0), half_pi)))
            t_out[i, 0], z_out[i, 0], u_out[i, 0] = 0.0, z, u
            col = 1
            for step in range(steps):
                end = start + hi
                s_mid = ci * (1.0 - math.sin(min(max((start + 0.5 * hi) / tau, 0.0), half_pi)))
                s_end = ci * (1.0 - math.sin(min(max(end / tau, 0.0), half_pi)))
                k1z, k1u = u, -ai * u - wi * z + s_start * z
                z2, u2 = z + half_h * k1z, u + half_h * k1u
                k2z, k2u = u2, -ai * u2 - wi * z2 + s_mid * z2
                z3, u3 = z + half_h * k2z, u + half_h * k2u
                k3z, k3u = u3, -ai * u3 - wi * z3 + s_mid * z3
                z4, u4 = z + hi * k3z, u + hi * k3u
                k4z, k4u = u4, -ai * u4 - wi * z4 + s_end * z4
                z = z + sixth_h * (k1z + 2 * k2z + 2 * k3z + k4z)
                u = u + sixth_h * (k1u + 2 * k2u + 2 * k3u + k4u)
                start, s_start = end, s_end
                if (step + 1) % keep == 0:
                    t_out[i, col], z_out[i, col], u_out[i, col] = end, z, u
                    col += 1

    return kernel


def curl_drift(z0, u0, a, w_sq, beta, rho: float, tau: float, t_active, steps: int, keep: int):
    """The off-centre drift of a part under a fade-out curl (and a radial hold), by classical RK4.

    With the offset from the curl's centre as a complex number ``z`` (docs/notes.md, the drift):
    ``z'' = -a z' - w_sq z + i (beta/rho) g(t) z``, ``g(t) = 1 - sin(t / tau)`` on ``[0, t_active]``, in
    ``steps`` equal steps per trial (``h = t_active / steps``, the step times accumulated step by step).

    Parameters
    ----------
    z0, u0 : (N,) complex arrays
        Offset and velocity at t = 0.
    a, w_sq, beta : (N,) float arrays
        ``k/rho``, ``beta_r/rho`` (0 without a hold) and the curl's ``beta`` of each trial.
    rho : float
        The part's density.
    tau : float
        The fade-out time scale.
    t_active : (N,) float array
        How long each trial's drift is integrated.
    steps, keep : int
        The number of steps, and every how many a sample is kept.

    Returns
    -------
    t, z, u : (N, steps // keep + 1) arrays
        Sample times (from 0) and the offset and velocity there; the first column is the start.
    """
    z0 = np.ascontiguousarray(z0, dtype=complex)
    u0 = np.ascontiguousarray(u0, dtype=complex)
    n, cols = len(z0), steps // keep + 1
    flat = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (n,))) for v in (a, w_sq, t_active, beta)]
    if n > 1 and shared_rows(*flat):
        # the drift is linear in (z0, u0): the responses to (1, 0) and (0, 1), computed once, combined per trial
        t_b, z_b, u_b = _curl_drift_rows(np.array([1.0, 0.0], dtype=complex), np.array([0.0, 1.0], dtype=complex),
                                         [v[:1].repeat(2) for v in flat], rho, tau, steps, keep)
        return (np.broadcast_to(t_b[:1], (n, cols)).copy(), z0[:, None] * z_b[0] + u0[:, None] * z_b[1],
                z0[:, None] * u_b[0] + u0[:, None] * u_b[1])
    groups = row_groups(*flat) if n > 1 else None
    if groups is not None:
        # the same, once per group of trials with the same values
        first, inverse = groups
        unit = np.tile(np.array([1.0, 0.0], dtype=complex), len(first)), np.tile(np.array([0.0, 1.0], dtype=complex),
                                                                                  len(first))
        t_b, z_b, u_b = _curl_drift_rows(*unit, [v[first].repeat(2) for v in flat], rho, tau, steps, keep)
        z_1, z_2, u_1, u_2 = z_b[0::2][inverse], z_b[1::2][inverse], u_b[0::2][inverse], u_b[1::2][inverse]
        return t_b[0::2][inverse], z0[:, None] * z_1 + u0[:, None] * z_2, z0[:, None] * u_1 + u0[:, None] * u_2
    return _curl_drift_rows(z0, u0, flat, rho, tau, steps, keep)


def _curl_drift_rows(z0, u0, flat, rho: float, tau: float, steps: int, keep: int):
    """:func:`curl_drift` on prepared rows: ``flat`` is ``(a, w_sq, t_active, beta)``, each (N,)."""
    n, cols = len(z0), steps // keep + 1
    t_out, z_out, u_out = np.empty((n, cols)), np.empty((n, cols), dtype=complex), np.empty((n, cols), dtype=complex)
    coef = np.ascontiguousarray(1j * flat[3] / rho)
    _run(_curl_drift_kernel, z0, u0, flat[0], flat[1], coef, float(tau), flat[2] / steps, int(steps), int(keep),
         t_out, z_out, u_out)
    return t_out, z_out, u_out


@functools.cache
def _moved_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(c_s, th_s, step, turn, keep):  # pragma: no cover - compiled
        n, m = th_s.shape
        for i in range(n):
            keep[i, 0] = keep[i, m - 1] = True
            rx, ry, rth = c_s[i, 0, 0], c_s[i, 0, 1], th_s[i, 0]
            for j in range(1, m - 1):
                if math.hypot(c_s[i, j, 0] - rx, c_s[i, j, 1] - ry) >= step or abs(th_s[i, j] - rth) >= turn:
                    keep[i, j] = True
                    rx, ry, rth = c_s[i, j, 0], c_s[i, j, 1], th_s[i, j]

    return kernel


def moved_mask(c_s, th_s, step: float, turn: float) -> np.ndarray:
    """Mask of samples (N, M) at least ``step`` (or ``turn`` rad) from the previous kept one, plus the first and
    the last: the samples where a part has moved enough to be looked at again.

    ``c_s`` (N, M, 2) are centroids and ``th_s`` (N, M) angles."""
    n, m = np.shape(th_s)
    keep = np.zeros((n, m), dtype=bool)
    if n and m:
        _run(_moved_kernel, np.ascontiguousarray(c_s, dtype=float), np.ascontiguousarray(th_s, dtype=float),
             float(step), float(turn), keep)
    return keep


@functools.cache
def _elementwise():
    """The closed forms of :mod:`fieldassembly.physics.closed_form` as numba gufuncs (they broadcast like numpy)."""
    import numba
    from numba import float64

    two = "(),(),(),()->(),()"

    @numba.guvectorize([(float64, float64, float64, float64, float64[:], float64[:])], two, cache=True)
    def fadeout(c, a, tau, rel, disp_out, vel_out):  # pragma: no cover - compiled
        w = 1.0 / tau
        end = tau * (math.pi / 2.0)
        s = min(max(rel, 0.0), end)
        e = math.exp(-a * s)
        den = a * a + w * w
        sin, cos = math.sin(w * s), math.cos(w * s)
        vel = c * ((1.0 - e) / a - (a * sin - w * cos + w * e) / den)
        disp = c * (s / a - (1.0 - e) / (a * a) - (a * (1.0 - cos) / w - sin + w * (1.0 - e) / a) / den)
        decay = math.exp(-a * max(rel - end, 0.0))
        disp_out[0] = disp + vel * (1.0 - decay) / a
        vel_out[0] = vel * decay

    @numba.guvectorize([(float64[:], float64, float64, float64[:], float64[:])], "(n),(),()->(n),(n)", cache=True)
    def decay(v0, a, t, disp_out, vel_out):  # pragma: no cover - compiled
        e = math.exp(-a * t)
        for axis in range(v0.shape[0]):
            disp_out[axis] = v0[axis] * (1.0 - e) / a
            vel_out[axis] = v0[axis] * e

    @numba.guvectorize([(float64[:], float64[:], float64, float64, float64, float64[:], float64[:])],
                       "(n),(n),(),(),()->(n),(n)", cache=True)
    def oscillator(x0_, v0_, a, w0_sq, t, pos_out, vel_out):  # pragma: no cover - compiled
        half = a / 2.0
        disc = half * half - w0_sq
        if abs(disc) <= 1e-14 * max(w0_sq, 1e-300):
            decay_ = math.exp(-half * t)
            for axis in range(x0_.shape[0]):
                x0, v0 = x0_[axis], v0_[axis]
                pos_out[axis] = decay_ * (x0 + (v0 + half * x0) * t)
                vel_out[axis] = decay_ * (v0 - half * (v0 + half * x0) * t)
        elif disc < 0.0:
            decay_ = math.exp(-half * t)
            lam = math.sqrt(-disc)
            lt = lam * t
            cos, sin = math.cos(lt), math.sin(lt)
            for axis in range(x0_.shape[0]):
                x0, v0 = x0_[axis], v0_[axis]
                b = (v0 + half * x0) / lam
                pos_out[axis] = decay_ * (x0 * cos + b * sin)
                vel_out[axis] = decay_ * (v0 * cos - (half * b + lam * x0) * sin)
        else:
            root = math.sqrt(disc)
            r2 = -half - root
            r1 = w0_sq / r2
            e1, e2 = math.exp(r1 * t), math.exp(r2 * t)
            for axis in range(x0_.shape[0]):
                x0, v0 = x0_[axis], v0_[axis]
                c1 = (v0 - r2 * x0) / (r1 - r2)
                c2 = x0 - c1
                pos_out[axis] = c1 * e1 + c2 * e2
                vel_out[axis] = c1 * r1 * e1 + c2 * r2 * e2

    return fadeout, decay, oscillator


def _floats(*values):
    return tuple(np.asarray(v, dtype=float) for v in values)


def shared_rows(*values) -> bool:
    """Whether every trial (the first axis, of more than one) has the same values in each array: the closed form's
    factors are then computed once and scaled by each trial's initial state or gain (issue 19, the closed forms
    shared across trials). Arrays without a trial axis (scalars, a first axis of 1) are shared by every trial."""
    rows = [np.asarray(v) for v in values]
    many = [v for v in rows if v.ndim and v.shape[0] > 1]
    if not many:
        return False
    return all(bool((v == v[:1]).all()) for v in many)


def _first(value: np.ndarray) -> np.ndarray:
    return value[:1] if value.ndim and value.shape[0] > 1 else value


GROUP_SHARE = 8
"""Trials per distinct row, at least, for the closed forms' factors to be computed once per distinct row..."""

MAX_GROUPS = 8
"""...and at most this many distinct rows (each costs a call of its own)."""


def row_groups(*values) -> tuple[np.ndarray, np.ndarray] | None:
    """``(first, inverse)`` where the trials (the first axis, of more than one) fall into few groups with the same
    values in every array: ``first`` (G,) a trial of each group, ``inverse`` (N,) each trial's group. None where
    the groups are more than one in :data:`GROUP_SHARE` trials or more than :data:`MAX_GROUPS` (or a value is not
    finite): the factors are then
    computed per trial. A closed loop's stage ends some trials at its checkpoint and the others at its end, so its
    trials share two or three sets of times, not one (issue 19)."""
    rows = [np.asarray(v, dtype=float) for v in values]
    many = [v for v in rows if v.ndim and v.shape[0] > 1]
    if not many:
        return None
    n = many[0].shape[0]
    if any(v.shape[0] != n for v in many):
        return None
    table = np.concatenate([v.reshape(n, -1) for v in many], axis=1)
    if not np.isfinite(table).all():
        return None
    # rows grouped by a checksum (a sort of N numbers, not of N rows), each group then checked equal in full
    checksum = table @ np.linspace(1.0, 2.0, table.shape[1])
    _, first, inverse = np.unique(checksum, return_index=True, return_inverse=True)
    if len(first) > MAX_GROUPS or len(first) * GROUP_SHARE > n or not (table == table[first][inverse]).all():
        return None
    return first, inverse.ravel()


def _pick(value: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return value[rows] if value.ndim and value.shape[0] > 1 else value


@functools.cache
def _combine_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(x0, v0, f_x, f_v, g_x, g_v, pos, vel):  # pragma: no cover - compiled
        # pos[i, j, k] = x0[i, k] f_x[j] + v0[i, k] f_v[j], vel likewise with g: one pass, no temporaries
        for i in range(x0.shape[0]):
            for j in range(f_x.shape[0]):
                for k in range(x0.shape[1]):
                    pos[i, j, k] = x0[i, k] * f_x[j] + v0[i, k] * f_v[j]
                    vel[i, j, k] = x0[i, k] * g_x[j] + v0[i, k] * g_v[j]

    return kernel


def _combined(x0: np.ndarray, v0: np.ndarray, f_x, f_v, g_x, g_v) -> tuple[np.ndarray, np.ndarray]:
    """``x0 f_x + v0 f_v`` and ``x0 g_x + v0 g_v`` for initial states (N, 1, k) and shared factors (M,)."""
    n, k = max(x0.shape[0], v0.shape[0]), x0.shape[-1]
    x0 = np.ascontiguousarray(np.broadcast_to(x0, (n, 1, k))[:, 0, :])
    v0 = np.ascontiguousarray(np.broadcast_to(v0, (n, 1, k))[:, 0, :])
    m = len(f_x)
    pos, vel = np.empty((n, m, k)), np.empty((n, m, k))
    _run(_combine_kernel, x0, v0, *(np.ascontiguousarray(f, dtype=float) for f in (f_x, f_v, g_x, g_v)), pos, vel)
    return pos, vel


def fadeout_response(c, a, tau, t, t0=0.0):
    """:func:`fieldassembly.physics.closed_form.fadeout_response`, compiled: ``(u, u')``.

    The response is linear in the gain ``c``: where every trial has the same damping rate and times, the factors are
    computed for one trial at ``c = 1`` and scaled."""
    c, a, tau, rel = _floats(c, a, tau, np.asarray(t, dtype=float) - t0)
    if shared_rows(a, rel):
        disp, vel = _run(lambda: _elementwise()[0], 1.0, _first(a), tau, _first(rel))
        return c * disp, c * vel
    groups = row_groups(a, tau, rel) if rel.ndim == 2 else None
    if groups is not None:
        first, inverse = groups
        disp, vel = _run(lambda: _elementwise()[0], 1.0, _pick(a, first), _pick(tau, first), _pick(rel, first))
        return c * disp[inverse], c * vel[inverse]
    return _run(lambda: _elementwise()[0], c, a, tau, rel)


def decay_response(v0, a, t):
    """:func:`fieldassembly.physics.closed_form.decay_response` for planar motion, compiled: ``(u, u')``.

    ``v0`` has a last axis of two (x and y); ``a`` and ``t`` broadcast against the others, and each
    exponential is computed once for both axes, and once for every trial where all have the same rate and times."""
    v0, a, t = _floats(v0, a, t)
    planar = v0.ndim == 3 and v0.shape[1] == 1 and t.ndim == 2
    if shared_rows(a, t) and planar:
        disp, vel = _run(lambda: _elementwise()[1], np.ones(1), _first(a), _first(t))
        zero = np.zeros(disp.size)
        return _combined(np.zeros_like(v0), v0, zero, disp.ravel(), zero, vel.ravel())
    groups = row_groups(a, t) if planar else None
    if groups is not None:
        first, inverse = groups
        disp, vel = _run(lambda: _elementwise()[1], np.ones(1), _pick(a, first), _pick(t, first))
        disp, vel = disp.reshape(len(first), -1), vel.reshape(len(first), -1)
        zero = np.zeros(disp.shape[1])
        return _per_group(inverse, lambda rows, g: _combined(np.zeros_like(v0[rows]), v0[rows], zero, disp[g], zero,
                                                             vel[g]))
    return _run(lambda: _elementwise()[1], v0, a, t)


def _per_group(inverse: np.ndarray, combine) -> tuple[np.ndarray, np.ndarray]:
    """``combine(rows, g) -> (pos, vel)`` for each group's trials, gathered into arrays over all trials."""
    out = None
    for g in range(int(inverse.max()) + 1):
        rows = np.flatnonzero(inverse == g)
        pos, vel = combine(rows, g)
        if out is None:
            out = (np.empty((len(inverse), *pos.shape[1:])), np.empty((len(inverse), *vel.shape[1:])))
        out[0][rows], out[1][rows] = pos, vel
    return out


def oscillator_response(x0, v0, a, w0_sq, t):
    """:func:`fieldassembly.physics.closed_form.oscillator_response` for planar motion, compiled: ``(x, x')``.

    ``x0`` and ``v0`` have a last axis of two (x and y); ``a``, ``w0_sq`` and ``t`` broadcast against the others,
    and each exponential and sine is computed once for both axes. The response is linear in ``(x0, v0)``: where every
    trial has the same rate, stiffness and times, the two responses to ``(1, 0)`` and ``(0, 1)`` are computed once
    (as the two axes of one call) and combined."""
    x0, v0, a, w0_sq, t = _floats(x0, v0, a, w0_sq, t)
    planar = x0.ndim == 3 and x0.shape[1] == v0.shape[1] == 1 and t.ndim == 2
    if shared_rows(a, w0_sq, t) and planar:
        pos, vel = _run(lambda: _elementwise()[2], np.array([1.0, 0.0]), np.array([0.0, 1.0]), _first(a),
                        _first(w0_sq), _first(t))
        pos, vel = pos.reshape(-1, 2), vel.reshape(-1, 2)
        return _combined(x0, v0, pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1])
    groups = row_groups(a, w0_sq, t) if planar else None
    if groups is not None:
        first, inverse = groups
        g_count = len(first)
        pos, vel = _run(lambda: _elementwise()[2], np.array([1.0, 0.0]), np.array([0.0, 1.0]), _pick(a, first),
                        _pick(w0_sq, first), _pick(t, first))
        pos, vel = pos.reshape(g_count, -1, 2), vel.reshape(g_count, -1, 2)
        return _per_group(inverse, lambda rows, g: _combined(
            x0[rows] if x0.shape[0] > 1 else x0, v0[rows] if v0.shape[0] > 1 else v0,
            pos[g, :, 0], pos[g, :, 1], vel[g, :, 0], vel[g, :, 1]))
    return _run(lambda: _elementwise()[2], x0, v0, a, w0_sq, t)


@functools.cache
def _overlap_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(ring_x, ring_y, ring_start, ring_sign, normals, offsets, plane_start, poses, areas):  # pragma: no cover
        n_rings, n_pieces = len(ring_sign), len(plane_start) - 1
        size = 4 * (ring_x.shape[0] + normals.shape[0]) + 16
        ax, ay, bx, by, dist = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
        for k in range(poses.shape[0]):
            cos, sin = math.cos(poses[k, 2]), math.sin(poses[k, 2])
            total = 0.0
            for r in range(n_rings):
                lo, hi = ring_start[r], ring_start[r + 1]
                for p in range(n_pieces):
                    count = hi - lo
                    for i in range(count):
                        x, y = ring_x[lo + i], ring_y[lo + i]
                        ax[i] = poses[k, 0] + cos * x - sin * y
                        ay[i] = poses[k, 1] + sin * x + cos * y
                    for h in range(plane_start[p], plane_start[p + 1]):
                        nx, ny, off = normals[h, 0], normals[h, 1], offsets[h]
                        inside = 0
                        for i in range(count):
                            dist[i] = nx * ax[i] + ny * ay[i] - off
                            if dist[i] <= 0.0:
                                inside += 1
                        if inside == count:
                            continue
                        out = 0
                        if inside > 0:
                            # Sutherland-Hodgman, edge (i - 1, i): its end if inside, and the crossing if it crosses
                            px, py, dp = ax[count - 1], ay[count - 1], dist[count - 1]
                            for i in range(count):
                                qx, qy, dq = ax[i], ay[i], dist[i]
                                if out + 2 > size:
                                    areas[k] = math.nan
                                    return
                                if dp <= 0.0:
                                    if dq <= 0.0:
                                        bx[out], by[out] = qx, qy
                                        out += 1
                                    else:
                                        t = dp / (dp - dq)
                                        bx[out], by[out] = px + (qx - px) * t, py + (qy - py) * t
                                        out += 1
                                elif dq <= 0.0:
                                    t = dp / (dp - dq)
                                    bx[out], by[out] = px + (qx - px) * t, py + (qy - py) * t
                                    bx[out + 1], by[out + 1] = qx, qy
                                    out += 2
                                px, py, dp = qx, qy, dq
                        count = out
                        if count < 3:
                            count = 0
                            break
                        ax, bx = bx, ax
                        ay, by = by, ay
                    if count >= 3:
                        twice = 0.0
                        for i in range(count):
                            j = i + 1 if i + 1 < count else 0
                            twice += ax[i] * ay[j] - ax[j] * ay[i]
                        total += ring_sign[r] * abs(0.5 * twice)
            areas[k] = max(total, 0.0)

    return kernel


def overlap_areas(rings, pieces, poses) -> np.ndarray:
    """Areas of the overlap of a region with a polygon given as convex pieces, at K poses of the region.

    Parameters
    ----------
    rings : sequence of (n, 2) arrays
        The region's shell first, then its holes, in its own frame.
    pieces : sequence of (m, 2) arrays
        Counter-clockwise convex pieces with disjoint interiors (the other polygon, holes cut out).
    poses : (K, 3) array
        The region's frame in the pieces' frame, ``(x, y, theta)``.

    Returns
    -------
    (K,) array
        Each ring is clipped by each piece's half-planes (Sutherland-Hodgman; a non-convex ring clipped by a
        convex piece keeps its area, the zero-area bridges along the clip lines adding nothing), and the
        shell's areas less the holes' are summed.
    """
    from fieldassembly.geometry.clipping import convex_halfplanes

    rings = [np.asarray(r, dtype=float) for r in rings]
    ring_start = np.cumsum([0] + [len(r) for r in rings])
    verts = np.concatenate(rings)
    planes = [convex_halfplanes(np.asarray(p, dtype=float)) for p in pieces]
    plane_start = np.cumsum([0] + [len(p) for p in planes])
    normals = np.array([n for p in planes for n, _ in p], dtype=float).reshape(-1, 2)
    offsets = np.array([o for p in planes for _, o in p], dtype=float)
    poses = np.ascontiguousarray(poses, dtype=float).reshape(-1, 3)
    areas = np.zeros(len(poses))
    sign = np.array([1.0] + [-1.0] * (len(rings) - 1))
    _run(_overlap_kernel, np.ascontiguousarray(verts[:, 0]), np.ascontiguousarray(verts[:, 1]), ring_start, sign,
         normals, offsets, plane_start, poses, areas)
    if np.isnan(areas).any():
        raise ValueError("overlap_areas: a clipped ring outgrew its buffer (a ring and pieces of "
                         f"{len(verts)} and {len(offsets)} edges)")
    return areas


@functools.cache
def _line_bound_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(t, c, v, th, om, hull, radius, sign, left, paper, nx, ny, offset, depth, upper):  # pragma: no cover
        n, m = th.shape
        slack = np.empty(max(m - 1, 0))
        for i in range(n):
            for j in range(m - 1):
                dt = t[i, j + 1] - t[i, j]
                dv = math.hypot(v[i, j + 1, 0] - v[i, j, 0], v[i, j + 1, 1] - v[i, j, 1])
                acc = (dv + radius * abs(om[i, j + 1] - om[i, j])) / max(dt, 1e-300) + \
                    radius * max(om[i, j + 1] * om[i, j + 1], om[i, j] * om[i, j])
                slack[j] = dt * dt / 8.0 * 2.0 * acc + radius * abs(th[i, j + 1] - th[i, j]) + 1e-9 * radius
            far = True
            for j in range(m):
                centroid = c[i, j, 0] if paper else c[i, j, 0] * nx + c[i, j, 1] * ny - offset
                depth[i, j] = sign * centroid + radius
            if depth[i, m - 1] >= 0.0:
                far = False
            else:
                for j in range(m - 1):
                    if not (max(depth[i, j + 1], depth[i, j]) + slack[j] < 0.0):
                        far = False
                        break
            if not far:
                # the extreme of a linear function over the shell is taken at a vertex of its convex hull
                for j in range(m):
                    cos, sin = math.cos(th[i, j]), math.sin(th[i, j])
                    best = 0.0
                    for h in range(hull.shape[0]):
                        x = c[i, j, 0] + cos * hull[h, 0] - sin * hull[h, 1]
                        if not paper:
                            y = c[i, j, 1] + sin * hull[h, 0] + cos * hull[h, 1]
                            x = x * nx + y * ny - offset
                        if h == 0 or (left and x > best) or (not left and x < best):
                            best = x
                    depth[i, j] = sign * best
            for j in range(m - 1):
                upper[i, j] = max(depth[i, j + 1], depth[i, j]) + slack[j]

    return kernel


def line_bound(t, c, v, th, om, hull, radius: float, sign: float, left: bool, line) -> tuple[np.ndarray, np.ndarray]:
    """Depth of a part's shell over a dividing line at samples, and an upper bound between samples.

    ``t``, ``th``, ``om`` are (N, M) and ``c``, ``v`` (N, M, 2) samples of the motion; ``hull`` the shell's convex
    hull vertices about the centroid; ``sign`` +1 for the left half plane, -1 for the right; ``line`` a
    ``(nx, ny, offset)`` triple, or None for the paper's line ``x = 0``. The bound is that of
    ``fieldassembly.studies.montecarlo.batch._line_bound`` (its docstring), computed one trial at a time: a trial
    whose centroid bound stays below zero takes it as its depth, the others their hull's extreme vertex.
    """
    n, m = np.shape(th)
    depth, upper = np.empty((n, m)), np.empty((n, max(m - 1, 0)))
    nx, ny, offset = (0.0, 0.0, 0.0) if line is None else (float(v_) for v_ in line)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (t, c, v, th, om, hull)]
    _run(_line_bound_kernel, *arrays, float(radius), float(sign), bool(left), line is None, nx, ny, offset, depth, upper)
    return depth, upper
