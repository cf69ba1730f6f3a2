"""The paper's analytic laws, generalized, and their inverses.

Symbols (``docs/conventions.md``): ``rho`` density, ``k`` damping per unit area (``damping``),
``beta`` curl magnitude or radial stiffness, ``gamma`` push magnitude, ``eta`` the damping
reciprocal, ``G`` the integral of the time profile.

* Centering (eqs. 8–9, corrected in docs/notes.md): ``rho x'' + k x' + beta x = 0``, in all three
  damping regimes, with any initial velocity.
* Rotation and push (eqs. 15 and 17, generalized in docs/notes.md): a centered part under
  ``beta g(t) rot90(p - c)`` turns by ``theta = beta G / k``; under ``gamma g(t) n`` it slides
  ``d = gamma G / k``. Both are independent of rho, shape and size.
* The finite-time response ``theta(t)``, ``d(t)`` for the FadeOut and Constant profiles, and by
  quadrature for any other profile, and the active-phase fraction ``d1/d``.
* Every settle time of the package: :func:`centering_settle_time` (second order, every regime),
  :func:`first_order_settle_time` (a turn or slide under a FadeOut profile), and the slowest decay
  rate of a damped mode, :func:`slowest_decay_rate`.

Argument order: the part's ``density`` first, then ``damping``, then the field's magnitude or
stiffness and the profile (``docs/conventions.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, optimize

from fieldassembly.errors import InvalidFieldError
from fieldassembly.physics.fields.profiles import Constant, FadeOut, Profile
from fieldassembly.validators import number, positive

__all__ = [
    "PAPER_PROFILE",
    "damping_reciprocal",
    "rotation_angle",
    "curl_beta_for_angle",
    "push_distance",
    "push_gamma_for_distance",
    "damping_ratio",
    "centering_regime",
    "CenteringResponse",
    "centering",
    "centering_overshoot",
    "centering_settle_time",
    "FirstOrderResponse",
    "first_order_response",
    "fadeout_response",
    "decay_response",
    "oscillator_response",
    "active_phase_fraction",
    "fadeout_damping",
    "first_order_settle_time",
    "slowest_decay_rate",
]

SETTLE_DOUBLINGS = 200
"""Bound on the bracketing loops of the settle times (2^200 horizons is far beyond any budget)."""

PAPER_PROFILE = FadeOut()
"""The profile of eqs. 11 and (16): 1 - sin t on [0, pi/2]."""


def _profile_integral(profile: Profile) -> float:
    g = profile.integral
    if not math.isfinite(g) or g == 0.0:
        raise InvalidFieldError(
            f"profile {profile!r}: the rotation and push laws need a profile with a finite, "
            f"non-zero integral G, got G = {g!r}"
        )
    return g


def damping_reciprocal(damping: float, profile: Profile = PAPER_PROFILE) -> float:
    """eta = G / k; for the paper's profile eta = (pi - 2) / (2 k) (eq. 15)."""
    return _profile_integral(profile) / positive(damping, "damping")


def rotation_angle(beta: float, damping: float, profile: Profile = PAPER_PROFILE) -> float:
    """Total turn of a centered part under a curl of magnitude ``beta``: beta G / k (eq. 15).

    >>> round(rotation_angle(1.651163, 0.3), 6)
    3.141593
    """
    return number(beta, "beta") * damping_reciprocal(damping, profile)


def curl_beta_for_angle(theta: float, damping: float, profile: Profile = PAPER_PROFILE) -> float:
    """The curl magnitude that turns a centered part by ``theta`` radians (inverse of eq. 15).

    >>> round(curl_beta_for_angle(math.pi, 0.3), 6)
    1.651163
    """
    return number(theta, "theta") / damping_reciprocal(damping, profile)


def push_distance(gamma: float, damping: float, profile: Profile = PAPER_PROFILE) -> float:
    """Total slide under a push of magnitude ``gamma``: gamma G / k (eq. 17)."""
    return number(gamma, "gamma") * damping_reciprocal(damping, profile)


def push_gamma_for_distance(distance: float, damping: float, profile: Profile = PAPER_PROFILE) -> float:
    """The push magnitude that slides a part by ``distance`` (inverse of eq. 17)."""
    return number(distance, "distance") / damping_reciprocal(damping, profile)


# ----------------------------------------------------------------------------------------------
# Centering: rho x'' + k x' + beta x = 0
# ----------------------------------------------------------------------------------------------


def damping_ratio(density: float, damping: float, stiffness: float = 1.0) -> float:
    """zeta = k / (2 sqrt(rho beta)) (docs/notes.md, correction 1)."""
    rho = positive(density, "density")
    k = positive(damping, "damping")
    beta = positive(stiffness, "stiffness")
    return k / (2.0 * math.sqrt(rho * beta))


def centering_regime(density: float, damping: float, stiffness: float = 1.0) -> str:
    """``"underdamped"``, ``"critical"`` or ``"overdamped"`` (critical within 1e-12 in zeta)."""
    zeta = damping_ratio(density, damping, stiffness)
    if abs(zeta - 1.0) <= 1e-12:
        return "critical"
    return "underdamped" if zeta < 1.0 else "overdamped"


@dataclass(frozen=True)
class CenteringResponse:
    """Offset from the field center and its rate, at the requested times."""

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    regime: str


def centering(x0: float, t, density: float, damping: float, stiffness: float = 1.0,
              v0: float = 0.0) -> CenteringResponse:
    """Closed-form solution of ``rho x'' + k x' + beta x = 0`` with ``x(0) = x0, x'(0) = v0``.

    Parameters
    ----------
    x0, v0 : float
        Initial offset of the centroid from the field center (length) and its rate.
    t : float or array
        Times since the radial field was switched on.
    density, damping, stiffness : float
        rho, k and the radial stiffness beta (the paper uses beta = 1).

    Notes
    -----
    Underdamped (k² < 4 rho beta), docs/notes.md correction 1, with ``a = k/(2 rho)`` and
    ``lam = sqrt(4 rho beta - k²)/(2 rho)``::

        x = exp(-a t) [x0 cos(lam t) + ((v0 + a x0)/lam) sin(lam t)]

    For v0 = 0 and beta = 1 this is the corrected eq. 9. Critically damped:
    ``x = exp(-a t) (x0 + (v0 + a x0) t)``. Overdamped: a sum of two real exponentials.
    """
    rho = positive(density, "density")
    k = positive(damping, "damping")
    beta = positive(stiffness, "stiffness")
    t = np.asarray(t, dtype=float)
    a = k / (2.0 * rho)
    w0_sq = beta / rho
    regime = centering_regime(rho, k, beta)
    decay = np.exp(-a * t)
    if regime == "underdamped":
        lam = math.sqrt(4.0 * rho * beta - k * k) / (2.0 * rho)
        c, s = np.cos(lam * t), np.sin(lam * t)
        pos = decay * (x0 * c + (v0 + a * x0) / lam * s)
        vel = decay * (v0 * c - (a * v0 + w0_sq * x0) / lam * s)
    elif regime == "critical":
        pos = decay * (x0 + (v0 + a * x0) * t)
        vel = decay * (v0 - a * (v0 + a * x0) * t)
    else:
        mu = math.sqrt(a * a - w0_sq)
        # r1 r2 = w0²: the slow root from the fast one, without the cancellation of -a + mu
        r2 = -a - mu
        r1 = w0_sq / r2
        c1 = (v0 - r2 * x0) / (r1 - r2)
        c2 = x0 - c1
        pos = c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)
        vel = c1 * r1 * np.exp(r1 * t) + c2 * r2 * np.exp(r2 * t)
    return CenteringResponse(t, pos[()], vel[()], regime)


def centering_overshoot(density: float, damping: float, stiffness: float = 1.0) -> float:
    """First overshoot past the center as a fraction of ``|x0|`` (from rest).

    ``exp(-k pi / (2 rho lam))`` when underdamped (docs/notes.md), 0 otherwise: a critically damped or
    overdamped part released from rest never crosses the center.
    """
    rho = positive(density, "density")
    k = positive(damping, "damping")
    beta = positive(stiffness, "stiffness")
    if centering_regime(rho, k, beta) != "underdamped":
        return 0.0
    lam = math.sqrt(4.0 * rho * beta - k * k) / (2.0 * rho)
    return math.exp(-k * math.pi / (2.0 * rho * lam))


MAX_SWINGS = 1e9
"""Most half-oscillations an underdamped centering may take to settle (beyond, its timing has no digits left)."""


def centering_settle_time(x0: float, tolerance: float, density: float, damping: float,
                          stiffness: float = 1.0, v0: float = 0.0) -> float:
    """The time after which ``|x(t)| <= tolerance`` for good.

    Underdamped: the extrema of x are ``pi/lam`` apart and shrink by ``exp(-a pi/lam)`` each, so
    the last extremum above the tolerance is known in closed form and the crossing after it is
    found by a bracketed root. Otherwise x has at most one extremum, and the last crossing is
    bracketed from a dense grid and refined.
    """
    tol = positive(tolerance, "tolerance")
    rho = positive(density, "density")
    k = positive(damping, "damping")
    beta = positive(stiffness, "stiffness")
    a = k / (2.0 * rho)

    def pos(s: float) -> float:
        return float(centering(x0, s, rho, k, beta, v0).position)

    def excess(s: float) -> float:
        return abs(pos(s)) - tol

    if excess(0.0) <= 0 and v0 == 0.0:
        return 0.0
    regime = centering_regime(rho, k, beta)
    if regime == "underdamped":
        lam = math.sqrt(4.0 * rho * beta - k * k) / (2.0 * rho)
        w0_sq = beta / rho
        # first extremum at t_e >= 0 where v = 0: tan(lam t) = v0 lam / (a v0 + w0² x0)
        t_e = math.atan2(v0 * lam, a * v0 + w0_sq * x0) / lam
        if t_e < 0:
            t_e += math.pi / lam
        half = math.pi / lam
        amp = abs(pos(t_e))
        if amp <= tol:
            if excess(0.0) <= 0:
                return 0.0
            return _crossing(excess, 0.0, t_e, x0, tol, k, rho, beta, rtol=None)
        swings = math.log(amp / tol) / (a * half)
        if swings > MAX_SWINGS:
            raise InvalidFieldError(
                f"centering settle time: the offset {x0:g} would swing about {swings:.3g} times before it stays "
                f"within {tol:g} (damping {k:g}, density {rho:g}, stiffness {beta:g}); far too lightly damped to plan "
                f"(at most {MAX_SWINGS:g} swings)")
        n_last = math.floor(swings)
        t_lo = t_e + n_last * half
        for _ in range(SETTLE_DOUBLINGS):
            if not excess(t_lo + half) > 0:
                break
            t_lo += half
        return _crossing(excess, t_lo, t_lo + half, x0, tol, k, rho, beta)
    mu = math.sqrt(max(a * a - beta / rho, 0.0))
    # the slow rate a - mu, written as w0²/(a + mu) so that it does not cancel to 0 when a >> w0
    slow = (beta / rho) / (a + mu) if regime == "overdamped" else a
    horizon = 1.0 / slow
    t_hi = horizon
    for _ in range(SETTLE_DOUBLINGS):
        if not (excess(t_hi) > 0 or abs(float(centering(x0, t_hi, rho, k, beta, v0).velocity)) * horizon > tol):
            break
        t_hi *= 2.0
    else:
        raise InvalidFieldError(
            f"centering settle time: the offset {x0:g} does not settle to {tol:g} within {t_hi:.3g} time units "
            f"(damping {k:g}, density {rho:g}, stiffness {beta:g})")
    if not math.isfinite(t_hi):
        raise InvalidFieldError(
            f"centering settle time: not finite for damping {k:g}, density {rho:g}, stiffness {beta:g}")
    grid = np.linspace(0.0, t_hi, 2049)
    values = np.abs(centering(x0, grid, rho, k, beta, v0).position) - tol
    above = np.flatnonzero(values > 0)
    if above.size == 0:
        return 0.0
    i = above[-1]
    return _crossing(excess, grid[i], grid[i + 1], x0, tol, k, rho, beta)


def _crossing(excess, t_a: float, t_b: float, x0, tol, k, rho, beta, rtol: float | None = 1e-15) -> float:
    """The root of ``excess`` in [t_a, t_b]; an InvalidFieldError where rounding has lost the bracket."""
    try:
        if rtol is None:
            return optimize.brentq(excess, t_a, t_b, xtol=1e-13)
        return optimize.brentq(excess, t_a, t_b, xtol=1e-13, rtol=rtol)
    except ValueError:
        raise InvalidFieldError(
            f"centering settle time: the settling of the offset {x0:g} to {tol:g} cannot be resolved in double "
            f"precision near t = {t_a:.6g} (damping {k:g}, density {rho:g}, stiffness {beta:g})") from None


# ----------------------------------------------------------------------------------------------
# First-order response: rotation under a curl, translation under a push
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FirstOrderResponse:
    """Displacement (angle or distance) and its rate for ``u' + (k/rho) u = (m/rho) g(t)``."""

    times: np.ndarray
    displacement: np.ndarray
    rate: np.ndarray
    total: float


def first_order_response(magnitude: float, t, density: float, damping: float,
                         profile: Profile = PAPER_PROFILE) -> FirstOrderResponse:
    """Angle turned under a curl (``magnitude = beta``) or distance slid under a push (``gamma``).

    A centered part at rest at t = 0 obeys ``u' + (k/rho) u = (m/rho) g(t)`` (eq. 12 for the curl;
    the same law for the push). The total as t → ∞ is ``m G / k`` (eqs. 15, 17).

    FadeOut and Constant profiles are solved in closed form; any other profile by adaptive
    quadrature of the convolution (accuracy about 1e-10).
    """
    rho = positive(density, "density")
    k = positive(damping, "damping")
    t = np.asarray(t, dtype=float)
    a = k / rho
    c = float(magnitude) / rho
    if isinstance(profile, FadeOut):
        disp, vel = fadeout_response(c, a, profile.tau, t, profile.t0)
        total = float(magnitude) * profile.integral / k
    elif isinstance(profile, Constant):
        s = np.maximum(t - max(profile.start, 0.0), 0.0)
        e = np.exp(-a * s)
        vel = c * profile.value * (1.0 - e) / a
        disp = c * profile.value * (s / a - (1.0 - e) / (a * a))
        total = math.inf if profile.value != 0 else 0.0
    else:
        disp, vel = _response_by_quadrature(c, a, t, profile)
        g = profile.integral
        total = float(magnitude) * g / k if math.isfinite(g) else math.inf
    return FirstOrderResponse(t, np.asarray(disp)[()], np.asarray(vel)[()], total)


def fadeout_response(c, a, tau, t, t0=0.0):
    """Closed-form response of ``u'' + a u' = c g(t)`` from rest, g the FadeOut profile (t0, tau).

    Every argument broadcasts, so one call serves many trials with their own ``c = m/rho``,
    ``a = k/rho`` and ``tau``. Returns ``(u, u')``. With ``s = t - t0`` and ``w = 1/tau``, for s in the
    active phase [0, tau pi/2] (hand derivation of the convolution of eq. 12)::

        u' = c [(1 - e^{-as})/a - (a sin ws - w cos ws + w e^{-as}) / (a² + w²)]
        u  = c [s/a - (1 - e^{-as})/a² - (a (1 - cos ws)/w - sin ws + w (1 - e^{-as})/a) / (a² + w²)]

    and afterwards a free exponential decay of u'.
    """
    c = np.asarray(c, dtype=float)
    a = np.asarray(a, dtype=float)
    tau = np.asarray(tau, dtype=float)
    w = 1.0 / tau
    end = tau * (math.pi / 2.0)
    rel = np.asarray(t, dtype=float) - t0
    s = np.clip(rel, 0.0, end)
    e = np.exp(-a * s)
    den = a * a + w * w
    vel = c * ((1.0 - e) / a - (a * np.sin(w * s) - w * np.cos(w * s) + w * e) / den)
    disp = c * (s / a - (1.0 - e) / (a * a)
                - (a * (1.0 - np.cos(w * s)) / w - np.sin(w * s) + w * (1.0 - e) / a) / den)
    decay = np.exp(-a * np.maximum(rel - end, 0.0))
    disp = disp + vel * (1.0 - decay) / a
    return disp, vel * decay


def decay_response(v0, a, t):
    """Free motion under damping only, ``u'' = -a u'`` with ``u(0) = 0, u'(0) = v0``: ``(u, u')``."""
    e = np.exp(-np.asarray(a, dtype=float) * np.asarray(t, dtype=float))
    return v0 * (1.0 - e) / a, v0 * e


def oscillator_response(x0, v0, a, w0_sq, t):
    """``x'' + a x' + w0² x = 0`` from ``(x0, v0)`` in every damping regime, broadcasting: ``(x, x')``.

    With ``a = k/rho`` and ``w0² = beta/rho`` this is the centering law of eq. 8 (corrected in
    docs/notes.md). In real arithmetic, with ``s = -a/2`` and ``D = a²/4 - w0²``:

    * underdamped (``D < 0``, ``l = sqrt(-D)``): ``x = e^{st} [x0 cos lt + B sin lt]``,
      ``x' = e^{st} [v0 cos lt + (s B - l x0) sin lt]``, ``B = (v0 - s x0) / l``;
    * overdamped (``D > 0``): ``x = c1 e^{r1 t} + c2 e^{r2 t}`` with the roots ``s ± sqrt(D)``, the slow one
      taken as ``w0² / r_fast`` (no cancellation of ``-a/2 + sqrt(D)`` when a >> w0);
    * within 1e-14 relative of critical damping: ``x = e^{st} (x0 + (v0 - s x0) t)``.

    The regimes are decided on the shape of ``(a, w0²)`` and the times enter in the exponentials and
    the sines only, so a batch of trials with their own time grids costs one exponential per time.
    """
    a, w0_sq = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(w0_sq, dtype=float))
    x0, v0 = (np.asarray(v, dtype=float) for v in (x0, v0))
    t = np.asarray(t, dtype=float)
    half = a / 2.0
    disc = half * half - w0_sq
    near = np.abs(disc) <= 1e-14 * np.maximum(w0_sq, 1e-300)
    under = (disc < 0.0) & ~near
    over = (disc > 0.0) & ~near
    shape = np.broadcast_shapes(a.shape, x0.shape, v0.shape, t.shape)
    pos, vel = np.zeros(shape), np.zeros(shape)
    decay = np.exp(-half * t) if (under.any() or near.any()) else None
    if under.any():
        lam = np.sqrt(np.where(under, -disc, 1.0))
        b = (v0 + half * x0) / lam
        lt = lam * t
        cos, sin = np.cos(lt), np.sin(lt)
        pos_u = decay * (x0 * cos + b * sin)
        vel_u = decay * (v0 * cos - (half * b + lam * x0) * sin)
        pos, vel = (pos_u, vel_u) if under.all() else (np.where(under, pos_u, pos), np.where(under, vel_u, vel))
    if over.any():
        root = np.sqrt(np.where(over, disc, 1.0))
        r2 = -half - root
        r1 = w0_sq / r2
        c1 = (v0 - r2 * x0) / np.where(over, r1 - r2, 1.0)
        c2 = x0 - c1
        e1, e2 = np.exp(r1 * t), np.exp(r2 * t)
        pos_o, vel_o = c1 * e1 + c2 * e2, c1 * r1 * e1 + c2 * r2 * e2
        pos, vel = (pos_o, vel_o) if over.all() else (np.where(over, pos_o, pos), np.where(over, vel_o, vel))
    if near.any():
        pos = np.where(near, decay * (x0 + (v0 + half * x0) * t), pos)
        vel = np.where(near, decay * (v0 - half * (v0 + half * x0) * t), vel)
    if pos.shape != shape:
        pos, vel = np.broadcast_to(pos, shape).copy(), np.broadcast_to(vel, shape).copy()
    return pos, vel


def _response_by_quadrature(c: float, a: float, t: np.ndarray, profile: Profile):
    lo = max(profile.support[0], 0.0)
    pts = [p for p in profile.breakpoints if math.isfinite(p)]
    flat_t = np.atleast_1d(t)
    disp = np.empty_like(flat_t)
    vel = np.empty_like(flat_t)
    for i, ti in enumerate(flat_t):
        hi = min(ti, profile.support[1])
        if hi <= lo:
            disp[i] = vel[i] = 0.0
            continue
        inner = [p for p in pts if lo < p < hi] or None
        # u(t) = c ∫ g(s) e^{-a(t-s)} ds; x(t) = c ∫ g(s) (1 - e^{-a(t-s)}) / a ds
        vel[i] = c * integrate.quad(lambda s: float(profile(s)) * math.exp(-a * (ti - s)), lo, hi,
                                    points=inner, epsabs=1e-13, epsrel=1e-11, limit=400)[0]
        disp[i] = c * integrate.quad(lambda s: float(profile(s)) * -math.expm1(-a * (ti - s)) / a, lo, hi,
                                     points=inner, epsabs=1e-13, epsrel=1e-11, limit=400)[0]
    return disp.reshape(t.shape), vel.reshape(t.shape)


def active_phase_fraction(density: float, damping: float, tau: float = 1.0) -> float:
    """d1/d: the share of a FadeOut push's distance covered while the field is on.

    With ``a = k tau / rho`` (time scale ``tau`` folded in) docs/notes.md gives::

        d1/d = [pi/(2a) + (1-a)/(1+a²) - (1/a + 1/(1+a²)) (1 - e^{-a pi/2})/a] / ((pi/2 - 1)/a)

    >>> round(active_phase_fraction(1.0, 0.3), 3)
    0.291
    """
    k = positive(damping, "damping")
    rho = positive(density, "density")
    a = k * positive(tau, "tau") / rho
    numerator = (math.pi / (2 * a) + (1 - a) / (1 + a * a)
                 - (1 / a + 1 / (1 + a * a)) * (-math.expm1(-a * math.pi / 2)) / a)
    return numerator / ((math.pi / 2 - 1) / a)


def fadeout_damping(ratio, density: float, tau: float, t_early: float, t_late, damping: float,
                    span: float = 4.0, iterations: int = 60):
    """The damping ``k`` under which eq. 12's fade-out response from rest covers ``ratio`` times at ``t_late``
    what it covers at ``t_early``, and ``d ln ratio / d ln k`` there.

    ``u(t_late) / u(t_early)`` does not depend on the field's magnitude (the response is linear in it) and falls
    monotonically with ``k`` (:func:`fadeout_response`; checked for ``a tau`` from 0.01 to 100): bisection on
    ``ln k`` within ``[damping / span, damping span]``, every argument but ``density``, ``tau`` and ``t_early``
    broadcasting. Where the ratio lies outside what that interval reaches, the nearer end is returned.

    >>> k, _ = fadeout_damping(fadeout_response(1.0, 0.35, 1.0, 30.0)[0] / fadeout_response(1.0, 0.35, 1.0,
    ...                        math.pi / 2)[0], 1.0, 1.0, math.pi / 2, 30.0, 0.3)
    >>> round(float(k), 12)
    0.35
    """
    ratio = np.asarray(ratio, dtype=float)
    t_late = np.asarray(t_late, dtype=float)

    def log_ratio(k):
        a = k / density
        late = fadeout_response(1.0, a, tau, t_late)[0]
        early = fadeout_response(1.0, a, tau, t_early)[0]
        return np.log(late / early)

    target = np.log(np.maximum(ratio, np.finfo(float).tiny))
    lo = np.full(np.broadcast(ratio, t_late).shape, math.log(damping / span))
    hi = np.full(lo.shape, math.log(damping * span))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        above = log_ratio(np.exp(mid)) > target     # the ratio falls with k: the root lies higher
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    k = np.exp(0.5 * (lo + hi))
    step = 1e-4
    slope = (log_ratio(k * math.exp(step)) - log_ratio(k * math.exp(-step))) / (2.0 * step)
    return k, slope


def first_order_settle_time(magnitude, density, damping, profile: Profile, tolerance: float,
                            not_before_end: bool = True):
    """When the remaining turn or slide of a first-order response stays below ``tolerance`` for good.

    The response of ``u'' + a u' = (m/rho) g(t)`` from rest (eq. 12, ``a = k/rho``) to a profile that
    ends at ``T`` decays freely afterwards: its rate falls as ``e^{-a t}``, so the remaining
    displacement is ``|u'(T)| / a`` at ``T`` and the settle time follows in closed form,
    ``T + ln(remaining / tolerance) / a``.

    Parameters
    ----------
    magnitude : float or array
        beta (curl) or gamma (push); with a FadeOut profile, arrays give one settle time per element
        (per trial).
    density, damping : float or array
        rho and k, > 0.
    profile : Profile
        Any profile with a finite support; FadeOut in closed form, others through
        :func:`first_order_response`.
    tolerance : float
        Length (push) or radians (curl), > 0.
    not_before_end : bool
        With True (the planner's stage durations) the result is at least the end of the profile:
        it must run its course. With False the exact first time is returned, which lies before the
        end when the remaining displacement there is already below the tolerance (the response of a
        FadeOut profile of one sign moves one way only, so the remaining displacement only falls).
    """
    tol = positive(tolerance, "tolerance")
    end = profile.end()
    if not math.isfinite(end):
        raise InvalidFieldError(f"profile {profile!r}: a settle time needs a profile that ends")
    if isinstance(profile, FadeOut):
        density = np.asarray(density, dtype=float)
        a = np.asarray(damping, dtype=float) / density
        c = np.asarray(magnitude, dtype=float) / density
        _, rate = fadeout_response(c, a, profile.tau, end, profile.t0)
    else:
        a = np.asarray(damping / density, dtype=float)
        rate = np.asarray(first_order_response(magnitude, end, density, damping, profile).rate)
    remaining = np.abs(rate) / a
    out = np.where(remaining > tol, end + np.log(np.maximum(remaining, tol) / tol) / a, end)
    if not not_before_end:
        out = np.array(out, dtype=float)
        flat, shape = out.reshape(-1), out.shape
        mags = np.broadcast_to(np.asarray(magnitude, dtype=float), shape).reshape(-1)
        rhos = np.broadcast_to(np.asarray(density, dtype=float), shape).reshape(-1)
        ks = np.broadcast_to(np.asarray(damping, dtype=float), shape).reshape(-1)
        rem = np.broadcast_to(remaining, shape).reshape(-1)
        start = max(profile.support[0], 0.0)
        for i in np.flatnonzero(rem <= tol):
            total = float(mags[i]) * profile.integral / float(ks[i])

            def left(t: float, i=i, total=total) -> float:
                moved = first_order_response(mags[i], t, rhos[i], ks[i], profile).displacement
                return abs(total - float(moved)) - tol

            flat[i] = start if left(start) <= 0 else optimize.brentq(
                left, start, end, xtol=1e-12 * max(1.0, end), rtol=4 * np.finfo(float).eps)
        out = flat.reshape(shape)
    return out[()] if np.ndim(out) == 0 else out


def slowest_decay_rate(damping_rate: float, natural_frequency_sq: float) -> float:
    """Decay rate of the slowest mode of ``x'' + a x' + w0² x = 0``.

    ``a/2`` when the mode is underdamped or critical (``a² <= 4 w0²``); otherwise the slow real
    root ``a/2 - sqrt(a²/4 - w0²)``, written ``w0² / (a/2 + sqrt(a²/4 - w0²))`` so that it does not
    cancel when ``a >> w0``. With ``w0² = 0`` (no stiffness) the slowest mode does not decay: 0.

    >>> slowest_decay_rate(0.3, 1.0)
    0.15
    """
    a = number(damping_rate, "damping_rate")
    w0_sq = number(natural_frequency_sq, "natural_frequency_sq")
    half = 0.5 * a
    disc = half * half - w0_sq
    if disc <= 0.0:
        return half
    return w0_sq / (half + math.sqrt(disc))
