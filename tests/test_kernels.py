"""The compiled kernels of ``fieldassembly.physics.kernels`` against independent references.

References: the numpy code each kernel replaced (written out here: the RK4 recurrence of the curl's drift, the
kept-sample loop, the dividing-line bound), the numpy closed forms of ``physics.closed_form``, scipy's
``solve_ivp`` at rtol 1e-12 for the drift, and shapely's polygon intersection for the overlap areas. The
kernels do the same arithmetic in the same order, so against the numpy code the comparisons allow a few
ulps only (on this machine they are bit for bit); against the solver and shapely, the stated tolerances.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.integrate import solve_ivp

from fieldassembly.assembly.problem import PAPER_LINE, DividingLine, Side
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import convex_decomposition
from fieldassembly.geometry.pose import Pose
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics import kernels, polygon_kernels
from fieldassembly.studies.montecarlo.batch import _hull_vertices, _line_bound

ULPS = 4


def _numpy_drift(z, u, a, w_sq, beta, rho, tau, t_active, steps, keep):
    """The numpy RK4 recurrence the kernel replaced (the drift of docs/notes.md), vectorized over trials."""
    h = t_active / steps
    coef = 1j * beta / rho
    starts = np.empty((steps + 1,) + np.shape(a))
    starts[0] = 0.0
    for step in range(steps):
        starts[step + 1] = starts[step] + h

    def stiffness(times):
        return coef * (1.0 - np.sin(np.clip(times / tau, 0.0, math.pi / 2)))

    at_start, at_middle = stiffness(starts), stiffness(starts[:-1] + 0.5 * h)
    half_h, sixth_h = 0.5 * h, h / 6.0

    def accel(stiff, z_, u_):
        return -a * u_ - w_sq * z_ + stiff * z_

    times, zs, us = [np.zeros_like(a)], [z.copy()], [u.copy()]
    for step in range(steps):
        mid = at_middle[step]
        k1z, k1u = u, accel(at_start[step], z, u)
        k2z, k2u = u + half_h * k1u, accel(mid, z + half_h * k1z, u + half_h * k1u)
        k3z, k3u = u + half_h * k2u, accel(mid, z + half_h * k2z, u + half_h * k2u)
        k4z, k4u = u + h * k3u, accel(at_start[step + 1], z + h * k3z, u + h * k3u)
        z = z + sixth_h * (k1z + 2 * k2z + 2 * k3z + k4z)
        u = u + sixth_h * (k1u + 2 * k2u + 2 * k3u + k4u)
        if (step + 1) % keep == 0:
            times.append(starts[step + 1].copy())
            zs.append(z.copy())
            us.append(u.copy())
    return np.stack(times, -1), np.stack(zs, -1), np.stack(us, -1)


def _drift_case(n=40, seed=1):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=n) + 1j * rng.normal(size=n)
    u = 0.01 * (rng.normal(size=n) + 1j * rng.normal(size=n))
    return (z, u, rng.uniform(0.1, 0.6, n), rng.choice([0.0, 0.02], n), rng.uniform(0.5, 2.0, n), 1.3, 7.0,
            rng.uniform(2.0, 11.0, n))


def _close_in_ulps(got, want):
    got, want = np.asarray(got), np.asarray(want)
    if np.iscomplexobj(want):
        _close_in_ulps(got.real, want.real)
        _close_in_ulps(got.imag, want.imag)
        return
    np.testing.assert_array_max_ulp(got, want, maxulp=ULPS)


def test_the_curl_drift_kernel_is_the_numpy_recurrence():
    z, u, a, w_sq, beta, rho, tau, t_active = _drift_case()
    got = kernels.curl_drift(z, u, a, w_sq, beta, rho, tau, t_active, 256, 4)
    want = _numpy_drift(z, u, a, w_sq, beta, rho, tau, t_active, 256, 4)
    for g, w in zip(got, want):
        assert g.shape == w.shape == (len(z), 65)
        _close_in_ulps(g, w)


def test_the_curl_drift_kernel_agrees_with_an_ode_solver():
    # z'' = -a z' - w_sq z + i (beta/rho)(1 - sin(t/tau)) z, integrated by solve_ivp at rtol 1e-12: RK4 at 256 steps
    # (h = 0.006) is good to ~1e-10 of the offset's size (measured: 3.4e-11, the solver's own error included)
    # the examples' curls: tau = 1 (active phase pi/2), a radial hold of beta_r/rho = 1, |beta| 0.2 .. 1.4
    rng = np.random.default_rng(4)
    z, u = rng.normal(size=6) + 1j * rng.normal(size=6), 0.01 * (rng.normal(size=6) + 1j * rng.normal(size=6))
    a, w_sq, beta, rho, tau = rng.uniform(0.2, 0.5, 6), np.ones(6), rng.uniform(-1.4, 1.4, 6), 1.0, 1.0
    t_active = np.full(6, math.pi / 2)
    t_out, z_out, u_out = kernels.curl_drift(z, u, a, w_sq, beta, rho, tau, t_active, 256, 8)
    for i in range(len(z)):
        def rhs(t, y, i=i):
            zz, uu = y[0] + 1j * y[1], y[2] + 1j * y[3]
            acc = -a[i] * uu - w_sq[i] * zz + 1j * beta[i] / rho * (1.0 - math.sin(min(t / tau, math.pi / 2))) * zz
            return [uu.real, uu.imag, acc.real, acc.imag]

        sol = solve_ivp(rhs, (0.0, t_active[i]), [z[i].real, z[i].imag, u[i].real, u[i].imag], rtol=1e-12,
                        atol=1e-14, t_eval=np.minimum(t_out[i], t_active[i]))
        want_z, want_u = sol.y[0] + 1j * sol.y[1], sol.y[2] + 1j * sol.y[3]
        scale = np.abs(want_z).max() + np.abs(want_u).max()
        np.testing.assert_allclose(z_out[i], want_z, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(u_out[i], want_u, rtol=0, atol=1e-10 * scale)


def test_the_elementwise_kernels_are_the_numpy_closed_forms():
    rng = np.random.default_rng(3)
    n, m = 50, 64
    c, a = rng.uniform(0.01, 2, (n, 1)), rng.uniform(0.01, 1, (n, 1))
    t = rng.uniform(-5, 200, (n, m))
    for tau in (3.0, rng.uniform(1.0, 9.0, (n, 1))):
        for got, want in zip(kernels.fadeout_response(c, a, tau, t, 1.5), cf.fadeout_response(c, a, tau, t, 1.5)):
            _close_in_ulps(got, want)
    v0, tt = rng.normal(size=(n, 1, 2)), np.clip(t, 0.0, None)
    for got, want in zip(kernels.decay_response(v0, a, tt), cf.decay_response(v0, a[..., None], tt[..., None])):
        assert got.shape == (n, m, 2)
        _close_in_ulps(got, want)
    # every damping regime: under, exactly critical, over, and no spring at all
    for w_sq in (rng.uniform(0, 0.5, (n, 1)), (a / 2) ** 2, rng.uniform(0, 0.01, (n, 1)), np.zeros((n, 1))):
        x0 = rng.normal(size=(n, 1, 2))
        got = kernels.oscillator_response(x0, v0, a, w_sq, tt)
        want = cf.oscillator_response(x0, v0, a[..., None], w_sq[..., None], tt[..., None])
        for g, w in zip(got, want):
            assert g.shape == (n, m, 2)
            _close_in_ulps(g, w)


def test_trials_in_a_few_groups_share_the_factors_and_get_the_numpy_closed_forms():
    """A closed loop's stage ends some trials at its checkpoint and the others at its end: the trials fall into a few
    groups of equal rates and times, whose factors are computed once per group (``kernels.row_groups``). Each trial's
    response is still the numpy closed form's, to rounding (the factors are combined with the initial state, not
    evaluated at it: 1e-14 relative to the state), and the drift the per-trial recurrence's."""
    rng = np.random.default_rng(11)
    n, m = 64, 33
    durations = rng.choice([3.0, 5.0, 7.5], n)
    t = durations[:, None] * np.linspace(0.0, 1.0, m)[None, :]
    a, c = np.full((n, 1), 0.7), rng.normal(size=(n, 1))
    first, inverse = kernels.row_groups(a, t)
    assert len(first) == 3 and np.array_equal(durations[first][inverse], durations)
    assert kernels.row_groups(a, rng.uniform(0, 1, (n, m))) is None          # every trial its own: per trial
    for got, want in zip(kernels.fadeout_response(c, a, 2.0, t), cf.fadeout_response(c, a, 2.0, t)):
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
    v0, x0, w_sq = rng.normal(size=(n, 1, 2)), rng.normal(size=(n, 1, 2)), np.full((n, 1), 0.9)
    for got, want in zip(kernels.decay_response(v0, a, t), cf.decay_response(v0, a[..., None], t[..., None])):
        assert got.shape == (n, m, 2)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
    for got, want in zip(kernels.oscillator_response(x0, v0, a, w_sq, t),
                         cf.oscillator_response(x0, v0, a[..., None], w_sq[..., None], t[..., None])):
        assert got.shape == (n, m, 2)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
    z, u = rng.normal(size=n) + 1j * rng.normal(size=n), 0.01j * rng.normal(size=n)
    rates, holds, beta = np.full(n, 0.3), np.full(n, 0.02), np.full(n, 1.1)
    got = kernels.curl_drift(z, u, rates, holds, beta, 1.3, 7.0, durations, 64, 4)
    want = _numpy_drift(z, u, rates, holds, beta, 1.3, 7.0, durations, 64, 4)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-14)


def _numpy_moved(c_s, th_s, step, turn):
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


def test_the_kept_samples_are_those_of_the_numpy_loop():
    rng = np.random.default_rng(8)
    c_s = np.cumsum(rng.normal(scale=0.004, size=(30, 200, 2)), axis=1)
    th_s = np.cumsum(rng.normal(scale=3e-4, size=(30, 200)), axis=1)
    got = kernels.moved_mask(c_s, th_s, 0.01, 1e-3)
    np.testing.assert_array_equal(got, _numpy_moved(c_s, th_s, 0.01, 1e-3))
    assert 0.05 < got.mean() < 0.9       # the case keeps some samples and drops others


def _holed_square() -> Part:
    square = [[0, 0], [3, 0], [3, 3], [0, 3]]
    return Part(square, holes=[[[1, 1], [2, 1], [2, 2], [1, 2]]])


@pytest.mark.parametrize("first, second", [
    ("rectangle", "slot_block"), ("T", "t_slot"), ("L", "notch_block"), ("dovetail", "dovetail_socket"),
    ("holed", "slot_block"), ("T", "holed"),
])
def test_overlap_areas_agree_with_shapely(first, second):
    parts = {name: _holed_square() if name == "holed" else make_shape(name) for name in (first, second)}
    p1, p2 = parts[first], parts[second]
    rng = np.random.default_rng(11)
    k = 400
    poses = np.column_stack([rng.uniform(-1, 1, (k, 2)) * (p1.radius + p2.radius) + p2.centroid - p1.centroid,
                             rng.uniform(-math.pi, math.pi, k)])
    got = kernels.overlap_areas([p1.vertices_local, *p1.holes_local], convex_decomposition(
        shapely.Polygon(p2.vertices_local, list(p2.holes_local))), poses)
    frame2 = p2.polygon_world(Pose(0.0, 0.0, 0.0))
    want = np.array([p1.polygon_world(Pose(*pose)).intersection(frame2).area for pose in poses])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * min(p1.area, p2.area))
    assert 0.2 < np.mean(want > 0) < 0.9


@pytest.mark.parametrize("first, second", [
    ("rectangle", "slot_block"), ("T", "t_slot"), ("L", "notch_block"), ("dovetail", "dovetail_socket"),
    ("holed", "slot_block"), ("T", "holed"), ("rectangle", "holed"),
])
def test_polygon_distances_agree_with_shapely(first, second):
    parts = {name: _holed_square() if name == "holed" else make_shape(name) for name in (first, second)}
    p1, p2 = parts[first], parts[second]
    if first == "rectangle" and second == "holed":
        p1 = Part([[0, 0], [0.4, 0], [0.4, 0.4], [0, 0.4]])     # small enough to lie inside the hole
    rng = np.random.default_rng(12)
    k = 400
    spread = 1.5 * (p1.radius + p2.radius)
    poses1 = np.column_stack([rng.uniform(-1, 1, (k, 2)) * spread, rng.uniform(-math.pi, math.pi, k)])
    poses2 = np.column_stack([rng.uniform(-0.2, 0.2, (k, 2)), rng.uniform(-math.pi, math.pi, k)])
    if second == "holed":
        poses2[:] = 0.0
        poses1[: k // 4, :2] = rng.uniform(1.05, 1.55, (k // 4, 2))    # inside the hole, apart from its edges
    got = polygon_kernels.polygon_distances([p1.vertices_local, *p1.holes_local], [p2.vertices_local, *p2.holes_local],
                                    poses1, poses2)
    want = np.array([p1.polygon_world(Pose(*a)).distance(p2.polygon_world(Pose(*b))) for a, b in zip(poses1, poses2)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * (p1.radius + p2.radius))
    assert 0.1 < np.mean(want > 0) < 0.95       # both apart and overlapping poses are drawn


def _numpy_line_bound(part, side, line, motion):
    """The numpy bound the kernel replaced (batch._line_bound's docstring)."""
    t_s, c_s, v_s, th_s, om_s = motion
    radius = part.radius
    dt = np.diff(t_s, axis=1)
    acc = (np.hypot(*np.moveaxis(np.diff(v_s, axis=1), -1, 0)) + radius * np.abs(np.diff(om_s, axis=1))) / \
        np.maximum(dt, 1e-300) + radius * np.maximum(om_s[:, 1:] ** 2, om_s[:, :-1] ** 2)
    slack = dt * dt / 8.0 * 2.0 * acc + radius * np.abs(np.diff(th_s, axis=1)) + 1e-9 * radius
    centroid = c_s[..., 0] if line == PAPER_LINE else line.signed_distance(c_s)
    depth = side.sign * centroid + radius
    far = np.all(np.maximum(depth[:, 1:], depth[:, :-1]) + slack < 0.0, axis=1) & (depth[:, -1] < 0.0)
    near = np.flatnonzero(~far)
    rel = _hull_vertices(part)
    cos, sin = np.cos(th_s[near])[..., None], np.sin(th_s[near])[..., None]
    x = c_s[near][..., 0, None] + cos * rel[:, 0] - sin * rel[:, 1]
    if line != PAPER_LINE:
        y = c_s[near][..., 1, None] + sin * rel[:, 0] + cos * rel[:, 1]
        x = line.signed_distance(np.stack([x, y], axis=-1))
    depth[near] = side.sign * (x.max(axis=-1) if side is Side.LEFT else x.min(axis=-1))
    return depth, np.maximum(depth[:, 1:], depth[:, :-1]) + slack


@pytest.mark.parametrize("line", [PAPER_LINE, DividingLine(angle=0.3, offset=0.2)])
@pytest.mark.parametrize("side", [Side.LEFT, Side.RIGHT])
def test_the_line_bound_kernel_is_the_numpy_bound(side, line):
    part = make_shape("T")
    rng = np.random.default_rng(21)
    n, m = 40, 128
    t = np.cumsum(rng.uniform(0.05, 0.2, (n, m)), axis=1)
    # centroids from deep in the half plane to over the line, so both branches (far and measured) are taken
    start = -side.sign * rng.uniform(0.0, 3.0 * part.radius, n)
    x = start[:, None] + side.sign * np.cumsum(rng.uniform(0.0, 0.02, (n, m)), axis=1)
    c = np.stack([x, rng.normal(size=(n, 1)) + 0.01 * np.cumsum(rng.normal(size=(n, m)), axis=1)], axis=-1)
    v, th, om = rng.normal(scale=0.05, size=(n, m, 2)), np.cumsum(rng.normal(scale=0.01, size=(n, m)), axis=1), \
        rng.normal(scale=0.01, size=(n, m))
    from fieldassembly.assembly.planning.kinds import Motion

    motion = Motion(t, c, v, th, om)
    got, want = _line_bound(part, side, line, motion), _numpy_line_bound(part, side, line, motion)
    for g, w in zip(got, want):
        _close_in_ulps(g, w)
    assert 0 < np.mean(got[0] > 0) < 1
