"""The paper's closed forms (corrected per docs/notes.md) against independent ODE solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fieldassembly import InvalidFieldError
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.profiles import Constant, FadeOut, UserProfile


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
    # docs/notes.md correction 1: the printed coefficient k x0 / (4 rho - k^2) is wrong; the corrected one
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
    # docs/notes.md: first overshoot 0.62 x0 (rho 1, k 0.3), 0.16 x0 (k 1), 0.72 x0 (rho 2, k 0.3)
    assert cf.centering_overshoot(rho, k) == pytest.approx(expected, abs=0.005)
    # the first extremum after release is at t = pi / lam; solve_ivp puts it at -x0 exp(-k pi / (2 rho lam))
    lam = math.sqrt(4 * rho - k * k) / (2 * rho)
    first_extremum = ode_centering(1.0, 0.0, rho, k, 1.0, np.array([0.0, math.pi / lam]))[0, -1]
    assert first_extremum == pytest.approx(-math.exp(-k * math.pi / (2 * rho * lam)), rel=1e-9)
    assert cf.centering_overshoot(rho, k) == pytest.approx(-first_extremum, rel=1e-9)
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


def test_rotation_and_push_laws_against_reference_values():
    # paper section 3.2: k = 0.3, theta = pi -> beta = 0.6 pi / (pi - 2) = 1.651163
    assert cf.curl_beta_for_angle(math.pi, 0.3) == pytest.approx(1.651163, abs=5e-7)
    assert cf.rotation_angle(1.651163, 0.3) == pytest.approx(math.pi, abs=2e-6)
    # eq. 15: eta = (pi - 2) / (2 k)
    assert cf.damping_reciprocal(0.3) == pytest.approx((math.pi - 2) / 0.6, rel=1e-15)
    # eq. 15 and (17) written out: theta = beta (pi - 2) / (2 k), d = gamma (pi - 2) / (2 k)
    assert cf.curl_beta_for_angle(1.234, 0.7) == pytest.approx(1.234 * 2 * 0.7 / (math.pi - 2), rel=1e-15)
    assert cf.push_gamma_for_distance(2.5, 0.4) == pytest.approx(2.5 * 2 * 0.4 / (math.pi - 2), rel=1e-15)
    assert cf.push_distance(0.8, 0.4) == pytest.approx(0.8 * (math.pi - 2) / 0.8, rel=1e-15)
    # docs/notes.md: a time-scaled profile has G = tau (pi/2 - 1)
    tau = 2.5
    assert cf.rotation_angle(1.0, 0.3, FadeOut(tau=tau)) == pytest.approx(tau * (math.pi / 2 - 1) / 0.3, rel=1e-14)
    assert cf.push_gamma_for_distance(2.5, 0.4, FadeOut(tau=tau)) == pytest.approx(
        2.5 * 0.4 / (tau * (math.pi / 2 - 1)), rel=1e-14)


@pytest.mark.parametrize("tau", [1.0, 0.35, 2.5])
def test_planned_turn_is_reached_by_the_ode(tau):
    # independent: solve_ivp of eq. 12, rho theta'' + k theta' = beta g(t), for the beta the inverse gives
    rho, k, turn = 1.7, 0.45, -2.2
    profile = FadeOut(tau=tau)
    beta = cf.curl_beta_for_angle(turn, k, profile)
    end = tau * math.pi / 2
    rhs = lambda s, z: [z[1], (beta * float(profile(s)) - k * z[1]) / rho]
    on = solve_ivp(rhs, (0, end), [0.0, 0.0], rtol=1e-12, atol=1e-14, method="DOP853")
    theta_end, omega_end = on.y[:, -1]
    # after the profile ends the spin decays freely and adds rho omega / k
    assert theta_end + rho * omega_end / k == pytest.approx(turn, rel=1e-10)


# G by hand: 1 - sin t on [0, pi/2] integrates to pi/2 - 1 (scaled by tau, docs/notes.md); s (2 - s) on [0, 2] to 4/3;
# a constant profile never ends (an unbounded slide)
@pytest.mark.parametrize("profile, expected_integral", [
    (FadeOut(), math.pi / 2 - 1), (FadeOut(t0=0.5, tau=2.0), 2.0 * (math.pi / 2 - 1)), (Constant(0.7), math.inf),
    (UserProfile(lambda s: s * (2 - s), support=(0, 2)), 4.0 / 3.0)], ids=["paper", "scaled", "constant", "user"])
def test_first_order_response_matches_ode(profile, expected_integral):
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
    assert res.total == pytest.approx(m * expected_integral / k, rel=1e-12)


@pytest.mark.parametrize("ratio, expected", [(0.1, 0.109), (0.3, 0.291), (0.5, 0.434), (0.6, 0.493),
                                             (0.7, 0.545), (1.0, 0.670), (2.0, 0.878)])
def test_active_phase_fraction_table(ratio, expected):
    # docs/notes.md table of d1/d against k/rho
    assert cf.active_phase_fraction(1.0, ratio) == pytest.approx(expected, abs=6e-4)
    # independent: solve_ivp of the push law u'' + (k/rho) u' = g(t) over the active phase, over d = G/k (eq. 17)
    on = solve_ivp(lambda s, z: [z[1], 1.0 - math.sin(s) - ratio * z[1]], (0, math.pi / 2), [0.0, 0.0],
                   rtol=1e-12, atol=1e-14, method="DOP853")
    assert cf.active_phase_fraction(1.0, ratio) == pytest.approx(on.y[0, -1] / ((math.pi / 2 - 1) / ratio), rel=1e-9)


def test_active_phase_threshold_of_notes():
    # docs/notes.md: d2/d > 1/2 (d1/d < 1/2) holds only for k/rho < 0.6131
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
        (lambda: cf.rotation_angle("fast", 0.3), "beta: expected a number, got 'fast'"),
        (lambda: cf.curl_beta_for_angle(None, 0.3), "theta: expected a number, got None"),
        (lambda: cf.push_distance("x", 0.3), "gamma: expected a number, got 'x'"),
        (lambda: cf.push_gamma_for_distance(float("inf"), 0.3), "distance: expected a finite number, got inf"),
        (lambda: cf.slowest_decay_rate("a", 1.0), "damping_rate: expected a number, got 'a'"),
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
    c = 0.8 / 1.3
    disp, rate = cf.fadeout_response(c, a, tau, 5.0)
    for i in range(3):
        # reference: solve_ivp of u'' + a u' = c g(t / tau), restarted where the profile ends
        end = tau[i] * math.pi / 2
        on = solve_ivp(lambda s, z: [z[1], c * (1 - math.sin(s / tau[i])) - a[i] * z[1]], (0, end), [0.0, 0.0],
                       rtol=1e-12, atol=1e-14, method="DOP853")
        off = solve_ivp(lambda s, z: [z[1], -a[i] * z[1]], (end, 5.0), on.y[:, -1], rtol=1e-12, atol=1e-14,
                        method="DOP853")
        assert disp[i] == pytest.approx(off.y[0, -1], rel=1e-10)
        assert rate[i] == pytest.approx(off.y[1, -1], rel=1e-10)


@pytest.mark.parametrize("rho, k, tau", [(1.0, 0.3, 1.0), (1.0, 0.255, 1.0), (2.5, 0.4, 0.5), (0.3, 1.2, 2.0)])
def test_the_damping_is_recovered_from_two_points_of_a_fadeout_response(rho, k, tau):
    # the ratio of the response at the end of the active phase and when it is over, from an independent ODE solution
    # of u'' + (k/rho) u' = g(t)/rho (eq. 12); the bisection starts from a damping 20% off
    t_c = tau * math.pi / 2
    profile = FadeOut(tau=tau)
    sol = solve_ivp(lambda s, y: [y[1], (float(profile(s)) - k * y[1]) / rho], (0, t_c), [0.0, 0.0],
                    rtol=1e-12, atol=1e-14, method="DOP853")
    u_c, v_c = sol.y[0, -1], sol.y[1, -1]
    whole = u_c + v_c * rho / k            # the free decay after the active phase coasts v rho / k
    found, slope = cf.fadeout_damping(whole / u_c, rho, tau, t_c, math.inf, 1.2 * k)
    assert float(found) == pytest.approx(k, rel=1e-9)
    # the slope d ln(ratio) / d ln k against a central difference of the ratio itself
    def ratio(kk):
        return float(cf.fadeout_response(1.0, kk / rho, tau, math.inf)[0] / cf.fadeout_response(1.0, kk / rho, tau,
                                                                                                 t_c)[0])
    h = 1e-5
    assert float(slope) == pytest.approx((math.log(ratio(k * math.exp(h))) - math.log(ratio(k * math.exp(-h))))
                                         / (2 * h), rel=1e-5)
    assert float(slope) < 0
