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

from fieldassembly.interrupts import deferred_signals

__all__ = ["load", "curl_drift", "moved_mask", "overlap_areas", "polygon_distances", "affine_plan_kernel",
           "fadeout_response", "decay_response", "oscillator_response"]


def load() -> None:
    """Import numba and build every kernel (the element-wise ones compiled or loaded from the cache), stopping signals
    held: about 1.3 s on a warm machine, which a Monte Carlo run spends before it writes anything
    (:mod:`fieldassembly.app.jobs.montecarlo`), so that a signal during its trials waits for one kernel call at most."""
    with deferred_signals():
        for factory in (_curl_drift_kernel, _moved_kernel, _elementwise, _overlap_kernel, _line_bound_kernel,
                        _distance_kernel, affine_plan_kernel):
            factory()


def _run(factory, *args):
    """Build (or fetch) ``factory``'s compiled kernel and call it with ``args``, stopping signals held."""
    with deferred_signals():
        return factory()(*args)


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
    n, cols = len(z0), steps // keep + 1
    t_out, z_out, u_out = np.empty((n, cols)), np.empty((n, cols), dtype=complex), np.empty((n, cols), dtype=complex)
    flat = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (n,))) for v in (a, w_sq, t_active)]
    coef = np.ascontiguousarray(1j * np.broadcast_to(np.asarray(beta, dtype=float), (n,)) / rho)
    _run(_curl_drift_kernel, z0, np.ascontiguousarray(u0, dtype=complex), flat[0], flat[1], coef, float(tau),
         flat[2] / steps, int(steps), int(keep), t_out, z_out, u_out)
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


def fadeout_response(c, a, tau, t, t0=0.0):
    """:func:`fieldassembly.physics.closed_form.fadeout_response`, compiled: ``(u, u')``."""
    c, a, tau, t = _floats(c, a, tau, t)
    return _run(lambda: _elementwise()[0], c, a, tau, t - t0)


def decay_response(v0, a, t):
    """:func:`fieldassembly.physics.closed_form.decay_response` for planar motion, compiled: ``(u, u')``.

    ``v0`` has a last axis of two (x and y); ``a`` and ``t`` broadcast against the others, and each
    exponential is computed once for both axes."""
    return _run(lambda: _elementwise()[1], *_floats(v0, a, t))


def oscillator_response(x0, v0, a, w0_sq, t):
    """:func:`fieldassembly.physics.closed_form.oscillator_response` for planar motion, compiled: ``(x, x')``.

    ``x0`` and ``v0`` have a last axis of two (x and y); ``a``, ``w0_sq`` and ``t`` broadcast against the others,
    and each exponential and sine is computed once for both axes."""
    return _run(lambda: _elementwise()[2], *_floats(x0, v0, a, w0_sq, t))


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


@functools.cache
def _distance_kernel():
    import numba

    @numba.njit(cache=True, nogil=True)
    def place(x, y, pose, out_x, out_y):  # pragma: no cover - compiled
        cos, sin = math.cos(pose[2]), math.sin(pose[2])
        for i in range(len(x)):
            out_x[i] = pose[0] + cos * x[i] - sin * y[i]
            out_y[i] = pose[1] + sin * x[i] + cos * y[i]

    @numba.njit(cache=True, nogil=True)
    def inside(px, py, xs, ys, start):  # pragma: no cover - compiled
        # even-odd over every ring: a point of a polygon with holes
        odd = False
        for r in range(len(start) - 1):
            lo, hi = start[r], start[r + 1]
            j = hi - 1
            for i in range(lo, hi):
                if (ys[i] > py) != (ys[j] > py):
                    if px < xs[j] + (py - ys[j]) * (xs[i] - xs[j]) / (ys[i] - ys[j]):
                        odd = not odd
                j = i
        return odd

    @numba.njit(cache=True, nogil=True)
    def point_segment(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
        dx, dy = bx - ax, by - ay
        length = dx * dx + dy * dy
        u = 0.0 if length == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / length, 0.0), 1.0)
        return math.hypot(px - ax - u * dx, py - ay - u * dy)

    @numba.njit(cache=True, nogil=True)
    def kernel(x1, y1, start1, x2, y2, start2, poses1, poses2, out):  # pragma: no cover - compiled
        wx1, wy1, wx2, wy2 = np.empty(len(x1)), np.empty(len(y1)), np.empty(len(x2)), np.empty(len(y2))
        for k in range(poses1.shape[0]):
            place(x1, y1, poses1[k], wx1, wy1)
            place(x2, y2, poses2[k], wx2, wy2)
            if inside(wx1[0], wy1[0], wx2, wy2, start2) or inside(wx2[0], wy2[0], wx1, wy1, start1):
                out[k] = 0.0
                continue
            best = math.inf
            for r in range(len(start1) - 1):
                lo, hi = start1[r], start1[r + 1]
                for i in range(lo, hi):
                    i2 = i + 1 if i + 1 < hi else lo
                    ax, ay, bx, by = wx1[i], wy1[i], wx1[i2], wy1[i2]
                    for q in range(len(start2) - 1):
                        lo2, hi2 = start2[q], start2[q + 1]
                        for j in range(lo2, hi2):
                            j2 = j + 1 if j + 1 < hi2 else lo2
                            cx, cy, dx, dy = wx2[j], wy2[j], wx2[j2], wy2[j2]
                            # proper or touching crossing: the orientations of each segment's ends about the other
                            o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
                            o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
                            o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
                            o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
                            if ((o1 > 0.0) != (o2 > 0.0)) and ((o3 > 0.0) != (o4 > 0.0)) and o1 != 0.0 and o2 != 0.0 \
                                    and o3 != 0.0 and o4 != 0.0:
                                best = 0.0
                                break
                            d = min(point_segment(ax, ay, cx, cy, dx, dy), point_segment(bx, by, cx, cy, dx, dy),
                                    point_segment(cx, cy, ax, ay, bx, by), point_segment(dx, dy, ax, ay, bx, by))
                            if d < best:
                                best = d
                        if best == 0.0:
                            break
                    if best == 0.0:
                        break
                if best == 0.0:
                    break
            out[k] = best

    return kernel


def _flat_rings(rings):
    rings = [np.asarray(r, dtype=float) for r in rings]
    verts = np.concatenate(rings)
    return (np.ascontiguousarray(verts[:, 0]), np.ascontiguousarray(verts[:, 1]),
            np.cumsum([0] + [len(r) for r in rings]))


def distance_function(rings1, rings2):
    """``distance(pose1, pose2) -> float``: :func:`polygon_distances` at one pair of ``(3,)`` frame poses, for an
    integrator's event (the kernel loaded here, stopping signals held; calling it needs no more holding)."""
    flat1, flat2 = _flat_rings(rings1), _flat_rings(rings2)
    out = np.empty(1)
    origin = np.zeros((1, 3))
    with deferred_signals():
        kernel = _distance_kernel()
        kernel(*flat1, *flat2, origin, origin, out)      # loads the machine code (a callback into Python)

    def distance(pose1, pose2) -> float:
        kernel(*flat1, *flat2, np.asarray(pose1, dtype=float).reshape(1, 3),
               np.asarray(pose2, dtype=float).reshape(1, 3), out)
        return float(out[0])

    return distance


def polygon_distances(rings1, rings2, poses1, poses2) -> np.ndarray:
    """Euclidean distances between two polygons (shell and holes each) at K pairs of poses; 0 where they meet.

    Parameters
    ----------
    rings1, rings2 : sequence of (n, 2) arrays
        Each polygon's shell first, then its holes, in its own frame.
    poses1, poses2 : (K, 3) arrays
        Each polygon's frame in the world, ``(x, y, theta)``.

    Returns
    -------
    (K,) array
        Where the polygons are disjoint, the least distance between an edge of one and an edge of the other
        (each the least of the four vertex-to-segment distances); 0 where two edges cross or a vertex of one lies
        inside the other (even-odd over its rings, which also finds one polygon wholly inside the other). Agrees
        with ``shapely.distance`` to rounding (``tests/test_kernels.py``).
    """
    poses1 = np.ascontiguousarray(poses1, dtype=float).reshape(-1, 3)
    poses2 = np.ascontiguousarray(poses2, dtype=float).reshape(-1, 3)
    out = np.empty(len(poses1))
    _run(_distance_kernel, *_flat_rings(rings1), *_flat_rings(rings2), poses1, poses2, out)
    return out


@functools.cache
def _ring_kernels():
    """Two pieces of :func:`affine_plan_kernel`: a ring's moments and one Sutherland–Hodgman pass."""
    import numba

    @numba.njit(cache=True, nogil=True)
    def ring_moments(xs, ys, n, ox, oy, out):  # pragma: no cover - compiled
        # geometry.moments.points_moments: Green's-theorem sums about (ox, oy), added into out
        a = sx = sy = sxx = syy = sxy = 0.0
        x0, y0 = xs[n - 1] - ox, ys[n - 1] - oy
        for i in range(n):
            x1, y1 = xs[i] - ox, ys[i] - oy
            cross = x0 * y1 - x1 * y0
            a += cross
            sx += (x0 + x1) * cross
            sy += (y0 + y1) * cross
            sxx += (x0 * x0 + x0 * x1 + x1 * x1) * cross
            syy += (y0 * y0 + y0 * y1 + y1 * y1) * cross
            sxy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross
            x0, y0 = x1, y1
        out[0] += a / 2.0
        out[1] += sx / 6.0
        out[2] += sy / 6.0
        out[3] += sxx / 12.0
        out[4] += syy / 12.0
        out[5] += sxy / 24.0

    @numba.njit(cache=True, nogil=True)
    def clip(xs, ys, ds, n, ox_, oy_):  # pragma: no cover - compiled
        # geometry.clipping._sutherland_hodgman, with the same rotation of the last edge's crossing to the end;
        # -1 when the output would outgrow the buffers
        out = 0
        capacity = ox_.shape[0]
        px, py, dp = xs[n - 1], ys[n - 1], ds[n - 1]
        for i in range(n):
            qx, qy, dq = xs[i], ys[i], ds[i]
            if out + 2 > capacity:
                return -1
            if dp <= 0.0:
                if dq <= 0.0:
                    ox_[out], oy_[out] = qx, qy
                    out += 1
                    px, py, dp = qx, qy, dq
                    continue
                t = dp / (dp - dq)
                ox_[out], oy_[out] = px + (qx - px) * t, py + (qy - py) * t
                out += 1
            elif dq <= 0.0:
                t = dp / (dp - dq)
                ox_[out], oy_[out] = px + (qx - px) * t, py + (qy - py) * t
                ox_[out + 1], oy_[out + 1] = qx, qy
                out += 2
            px, py, dp = qx, qy, dq
        if out > 0 and (ds[n - 1] <= 0.0) != (ds[0] <= 0.0):
            fx, fy = ox_[0], oy_[0]
            for i in range(out - 1):
                ox_[i], oy_[i] = ox_[i + 1], oy_[i + 1]
            ox_[out - 1], oy_[out - 1] = fx, fy
        return out

    return ring_moments, clip


@functools.cache
def _piece_kernels():
    """Two more pieces of :func:`affine_plan_kernel`: which lines cut a part, and the moments of its piece."""
    import numba

    ring_moments, clip = _ring_kernels()

    @numba.njit(cache=True, nogil=True)
    def cuts_of(wx, wy, shell_end, cx, cy, radius, slack, keys, lo, hi, lines, cuts):  # pragma: no cover
        # _AffineNode._piece: -1 when the region leaves nothing of the part, else the number of cutting lines
        n_near = 0
        for j in range(lo, hi):
            key = keys[j]
            d = lines[key, 0] * cx + lines[key, 1] * cy - lines[key, 2]
            margin = radius + slack + 1e-12 * abs(lines[key, 2])
            if d > margin:
                return -1
            if d >= -margin:
                cuts[n_near] = key
                n_near += 1
        n_cuts = 0
        for j in range(n_near):
            key = cuts[j]
            dmax, dmin = -math.inf, math.inf
            for i in range(shell_end):
                d = lines[key, 0] * wx[i] + lines[key, 1] * wy[i] - lines[key, 2]
                dmax = max(dmax, d)
                dmin = min(dmin, d)
            if dmax > 0.0:
                if dmin >= 0.0:
                    return -1
                cuts[n_cuts] = key
                n_cuts += 1
        return n_cuts

    @numba.njit(cache=True, nogil=True)
    def piece_moments(wx, wy, ring_start, cx, cy, cuts, n_cuts, lines, moments):  # pragma: no cover - compiled
        # PartAtPose.clipped_moments: every ring clipped by the cuts in order, then central_moments' raw sums;
        # False when a ring outgrew the buffers
        longest = 0
        for r in range(ring_start.shape[0] - 1):
            longest = max(longest, ring_start[r + 1] - ring_start[r])
        size = 2 * longest + 8
        ax, ay, bx, by, dist = np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size)
        moments[:] = 0.0
        for r in range(ring_start.shape[0] - 1):
            count = ring_start[r + 1] - ring_start[r]
            for i in range(count):
                ax[i], ay[i] = wx[ring_start[r] + i], wy[ring_start[r] + i]
            for j in range(n_cuts):
                key = cuts[j]
                for i in range(count):
                    dist[i] = lines[key, 0] * ax[i] + lines[key, 1] * ay[i] - lines[key, 2]
                count = clip(ax, ay, dist, count, bx, by)
                if count < 0:
                    return False
                if count < 3:
                    count = 0
                    break
                ax, bx = bx, ax
                ay, by = by, ay
            if count >= 3:
                ring_moments(ax, ay, count, cx, cy, moments)
        return True

    return cuts_of, piece_moments


@functools.cache
def affine_plan_kernel():
    """The compiled resultant of a field whose evaluation plan is affine leaves only
    (:mod:`fieldassembly.physics.fields.compiled`): the arithmetic of ``_AffineNode.evaluate`` and
    ``PartAtPose``, in the same order, one part at one pose. The caller holds stopping signals."""
    import numba

    cuts_of, piece_moments = _piece_kernels()

    @numba.njit(cache=True, nogil=True)
    def kernel(ring_x, ring_y, ring_start, floats, x, y, theta, laws, gains, key_start, keys, lines):  # pragma: no cover
        cx_l, cy_l, jxx_l, jyy_l, jxy_l, area, radius, extent = (floats[0], floats[1], floats[2], floats[3],
                                                                 floats[4], floats[5], floats[6], floats[7])
        c, s = math.cos(theta), math.sin(theta)
        cx, cy = c * cx_l - s * cy_l + x, s * cx_l + c * cy_l + y
        cc, ss, cs = c * c, s * s, c * s
        wjxx = cc * jxx_l - 2.0 * cs * jxy_l + ss * jyy_l
        wjyy = ss * jxx_l + 2.0 * cs * jxy_l + cc * jyy_l
        wjxy = cs * (jxx_l - jyy_l) + (cc - ss) * jxy_l
        nv = ring_x.shape[0]
        wx, wy = np.empty(nv), np.empty(nv)
        for i in range(nv):
            wx[i] = c * ring_x[i] - s * ring_y[i] + x
            wy[i] = s * ring_x[i] + c * ring_y[i] + y
        slack = 1e-12 * (abs(x) + abs(y) + extent)
        cuts = np.empty(max(keys.shape[0], 1), dtype=np.int64)
        moments = np.zeros(6)
        fx_total = fy_total = t_total = 0.0
        for leaf in range(laws.shape[0]):
            gain = gains[leaf]
            if gain == 0.0:
                continue
            a00, a01, a10, a11, b0, b1 = (laws[leaf, 0], laws[leaf, 1], laws[leaf, 2], laws[leaf, 3], laws[leaf, 4],
                                          laws[leaf, 5])
            n_cuts = cuts_of(wx, wy, ring_start[1], cx, cy, radius, slack, keys, key_start[leaf],
                             key_start[leaf + 1], lines, cuts)
            if n_cuts < 0:
                continue
            if n_cuts == 0:
                fx = area * (a00 * cx + a01 * cy + b0)
                fy = area * (a10 * cx + a11 * cy + b1)
                torque = a10 * wjxx - a01 * wjyy + (a11 - a00) * wjxy
            else:
                if not piece_moments(wx, wy, ring_start, cx, cy, cuts, n_cuts, lines, moments):
                    return math.nan, math.nan, math.nan
                p_area = moments[0]
                if p_area == 0.0:
                    continue
                rx, ry = moments[1] / p_area, moments[2] / p_area
                pjxx = moments[3] - p_area * rx * rx
                pjyy = moments[4] - p_area * ry * ry
                pjxy = moments[5] - p_area * rx * ry
                px, py = cx + rx, cy + ry
                fx = p_area * (a00 * px + a01 * py + b0)
                fy = p_area * (a10 * px + a11 * py + b1)
                torque = (rx * fy - ry * fx) + a10 * pjxx - a01 * pjyy + (a11 - a00) * pjxy
            fx_total += fx * gain
            fy_total += fy * gain
            t_total += torque * gain
        return fx_total, fy_total, t_total

    return kernel
