"""The paper's closed forms (corrected per NOTES.md) against independent ODE solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fieldassembly import InvalidFieldError
from fieldassembly import closed_form as cf
from fieldassembly.fields import Constant, FadeOut, UserProfile


def ode_centering(x0, v0, rho, k, beta, t):
    sol = solve_ivp(lambda s, y: [y[1], -(k * y[1] + beta * y[0]) / rho], (0, t[-1]), [x0, v0],
                    t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853")
    return sol.y


@pytest.mark.parametrize("rho, k, beta, v0", [(1.0, 0.3, 1.0, 0.0), (2.0, 0.3, 1.0, 0.4), (0.2, 1.5, 1.0, 0.0),
                                               (1.0, 2.0, 1.0, -0.3), (0.5, 0.8, 3.0, 0.1)])
def test_centering_matches_ode_in_every_regime(rho, k, beta, v0):
    # (1, 2, 1) is critically damped: zeta = k / (2 sqrt(rho beta)) = 1
    t = np.linspace(0, 40, 401)
    res = cf.centering(1.7, t, rho, k, beta, v0)
    ref = ode_centering(1.7, v0, rho, k, beta, t)
    np.testing.assert_allclose(res.position, ref[0], atol=1e-10)
    np.testing.assert_allclose(res.velocity, ref[1], atol=1e-10)


def test_regimes():
    assert cf.centering_regime(1.0, 0.3) == "underdamped"
    assert cf.centering_regime(1.0, 2.0) == "critical"
    assert cf.centering_regime(0.2, 1.5) == "overdamped"
    assert cf.damping_ratio(4.0, 1.0, 1.0) == pytest.approx(0.25)


def test_corrected_eq9_differs_from_printed_eq9():
    # NOTES.md correction 1: the printed coefficient k x0 / (4 rho - k^2) is wrong; the corrected one
    # k x0 / sqrt(4 rho - k^2) is what the ODE gives (checked above). Pin the difference.
    rho, k, x0 = 1.0, 0.3, 1.0
    lam = math.sqrt(4 * rho - k * k) / (2 * rho)
    t = np.linspace(0, 20, 2001)
    printed = np.exp(-k * t / (2 * rho)) * (x0 * np.cos(lam * t) + k * x0 / (4 * rho - k * k) * np.sin(lam * t))
    corrected = cf.centering(x0, t, rho, k).position
    ref = ode_centering(x0, 0.0, rho, k, 1.0, t)[0]
    np.testing.assert_allclose(corrected, ref, atol=1e-10)
    assert np.abs(printed - ref).max() > 0.03


@pytest.mark.parametrize("rho, k, expected", [(1.0, 0.3, 0.62), (1.0, 1.0, 0.16), (2.0, 0.3, 0.72)])
def test_overshoot_values_from_notes(rho, k, expected):
    # NOTES.md: first overshoot 0.62 x0 (rho 1, k 0.3), 0.16 x0 (k 1), 0.72 x0 (rho 2, k 0.3)
    assert cf.centering_overshoot(rho, k) == pytest.approx(expected, abs=0.005)
    lam = math.sqrt(4 * rho - k * k) / (2 * rho)
    assert cf.centering(1.0, math.pi / lam, rho, k).position == pytest.approx(-cf.centering_overshoot(rho, k), rel=1e-12)
    assert cf.centering_overshoot(0.2, 1.5) == 0.0


@pytest.mark.parametrize("rho, k, beta, v0", [(1.0, 0.3, 1.0, 0.0), (1.0, 0.3, 1.0, 0.5), (0.2, 1.5, 1.0, 0.0),
                                               (1.0, 2.0, 1.0, 0.0), (3.0, 0.2, 0.5, -0.2)])
def test_settle_time_is_the_last_tolerance_crossing(rho, k, beta, v0):
    x0, tol = 2.0, 1e-4
    ts = cf.centering_settle_time(x0, tol, rho, k, beta, v0)
    assert abs(cf.centering(x0, ts, rho, k, beta, v0).position) == pytest.approx(tol, rel=1e-8)
    # brute force: nothing after ts exceeds tol, and something just before it does
    after = np.linspace(ts, ts + 200, 200001)
    assert np.abs(cf.centering(x0, after, rho, k, beta, v0).position).max() <= tol * (1 + 1e-8)
    before = np.linspace(max(ts - 1.0, 0), ts, 1001)[:-1]
    assert np.abs(cf.centering(x0, before, rho, k, beta, v0).position).max() > tol


def test_rotation_law_and_inverse():
    # paper section 3.2: k = 0.3, theta = pi -> beta = 0.6 pi / (pi - 2) = 1.651163
    assert cf.curl_beta_for_angle(math.pi, 0.3) == pytest.approx(1.651163, abs=5e-7)
    assert cf.damping_reciprocal(0.3) == pytest.approx((math.pi - 2) / 0.6)
    assert cf.rotation_angle(cf.curl_beta_for_angle(1.234, 0.7), 0.7) == pytest.approx(1.234, rel=1e-15)
    assert cf.push_distance(cf.push_gamma_for_distance(2.5, 0.4), 0.4) == pytest.approx(2.5, rel=1e-15)
    tau = 2.5
    assert cf.rotation_angle(1.0, 0.3, FadeOut(tau=tau)) == pytest.approx(tau * (math.pi / 2 - 1) / 0.3)


@pytest.mark.parametrize("profile", [FadeOut(), FadeOut(t0=0.5, tau=2.0), Constant(0.7),
                                     UserProfile(lambda s: s * (2 - s), support=(0, 2))],
                         ids=["paper", "scaled", "constant", "user"])
def test_first_order_response_matches_ode(profile):
    rho, k, m = 1.3, 0.45, 0.8
    t = np.linspace(0, 25, 251)
    res = cf.first_order_response(m, t, rho, k, profile)
    stops = sorted({p for p in profile.breakpoints if 0 < p < 25} | {25.0})
    rhs = lambda s, z: [z[1], (m * float(profile(s)) - k * z[1]) / rho]
    y, t0, pieces = [0.0, 0.0], 0.0, []
    for t1 in stops:  # restart at profile kinks for an accurate reference
        sol = solve_ivp(rhs, (t0, t1), y, dense_output=True, rtol=1e-12, atol=1e-14, method="DOP853")
        pieces.append((t0, t1, sol.sol))
        y, t0 = sol.y[:, -1], t1
    ref = np.column_stack([next(f for a, b, f in pieces if a <= ti <= b)(ti) for ti in t])
    np.testing.assert_allclose(res.displacement, ref[0], atol=1e-9)
    np.testing.assert_allclose(res.rate, ref[1], atol=1e-9)
    if math.isfinite(res.total):
        assert res.total == pytest.approx(m * profile.integral / k, rel=1e-12)


@pytest.mark.parametrize("ratio, expected", [(0.1, 0.109), (0.3, 0.291), (0.5, 0.434), (0.6, 0.493),
                                             (0.7, 0.545), (1.0, 0.670), (2.0, 0.878)])
def test_active_phase_fraction_table(ratio, expected):
    # NOTES.md table of d1/d against k/rho
    assert cf.active_phase_fraction(1.0, ratio) == pytest.approx(expected, abs=6e-4)
    # independent: closed-form response at the end of the active phase over the total
    res = cf.first_order_response(1.0, math.pi / 2, 1.0, ratio, FadeOut())
    assert cf.active_phase_fraction(1.0, ratio) == pytest.approx(float(res.displacement) / res.total, rel=1e-12)


def test_active_phase_threshold_of_notes():
    # NOTES.md: d2/d > 1/2 (d1/d < 1/2) holds only for k/rho < 0.6131
    assert cf.active_phase_fraction(1.0, 0.6130) < 0.5 < cf.active_phase_fraction(1.0, 0.6132)
    # the time scale enters through a = k tau / rho
    assert cf.active_phase_fraction(1.0, 1.0, tau=0.5) == pytest.approx(cf.active_phase_fraction(1.0, 0.5))


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: cf.rotation_angle(1.0, 0.0), "damping: expected a finite number > 0, got 0.0"),
        (lambda: cf.curl_beta_for_angle(1.0, 0.3, Constant()), "finite, non-zero integral G"),
        (lambda: cf.centering(1.0, 1.0, -1.0, 0.3), "density: expected a finite number > 0"),
        (lambda: cf.centering_settle_time(1.0, 0.0, 1.0, 0.3), "tolerance: expected a finite number > 0"),
    ],
)
def test_bad_closed_form_input(call, words):
    with pytest.raises(InvalidFieldError) as info:
        call()
    assert words in str(info.value)


@pytest.mark.parametrize("rho, k, beta, v0", [(1.0, 0.3, 1.0, 0.2), (0.2, 1.5, 1.0, 0.0), (1.0, 2.0, 1.0, -0.3),
                                               (1.0, 2.0 * (1 + 1e-12), 1.0, 0.1)])
def test_vectorized_oscillator_matches_regime_closed_forms(rho, k, beta, v0):
    t = np.linspace(0, 30, 301)
    pos, vel = cf.oscillator_response(1.7, v0, k / rho, beta / rho, t)
    ref = cf.centering(1.7, t, rho, k, beta, v0)
    np.testing.assert_allclose(pos, ref.position, atol=1e-12)
    np.testing.assert_allclose(vel, ref.velocity, atol=1e-12)


def test_vectorized_fadeout_response_broadcasts_over_trials():
    a = np.array([0.2, 0.7, 1.9])
    tau = np.array([1.0, 0.4, 2.0])
    disp, rate = cf.fadeout_response(0.8 / 1.3, a, tau, 5.0)
    for i in range(3):
        ref = cf.first_order_response(0.8, 5.0, 1.3, a[i] * 1.3, FadeOut(tau=tau[i]))
        assert disp[i] == pytest.approx(float(ref.displacement), rel=1e-13)
        assert rate[i] == pytest.approx(float(ref.rate), rel=1e-12)
