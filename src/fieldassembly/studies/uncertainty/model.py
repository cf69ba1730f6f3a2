"""The uncertainty model of section 4 and the propagation of its sources to the final push.

Frames, units and symbols are in ``docs/conventions.md``. Section 4.1 of the paper names three
uncertainties at the start of the final horizontal push of P1, all relative to P2 (the paper: "the
uncertainties of P2 can be transformed to relative uncertainties of P1"):

* position: the reference point (P1's centroid) lies in a disk of radius ``r`` around its nominal
  place;
* orientation: P1's angle relative to P2 lies within ``±phi`` of its nominal value;
* velocity direction: the velocity of the generalized damper lies in a cone of half-angle ``eps``
  about the commanded push direction.

:class:`UncertaintyModel` holds these three numbers and the Coulomb coefficient ``mu`` of the
contacts during the push. The functions below bound how each source of error feeds them. They take
explicit numbers, never a plan, so a planner can call them with whatever it chose:

* :func:`rotation_error`, :func:`push_error`: relative errors on beta, gamma and k through the
  closed-form laws theta = beta G / k and d = gamma G / k (eqs. 15 and 17, docs/notes.md);
* :func:`centering_residual`: the offset and speed left by a finite-time centering (eq. 8 with the
  corrected solution of docs/notes.md, in every damping regime);
* :func:`curl_drift`: the translation of an off-center part under a curl, driven by
  ``F = beta S g(t) rot90(c - o)`` (docs/notes.md, "Resultants of affine fields");
* :func:`propagate_uncertainty`: all of the above, plus the sensing error on the initial angles,
  summed into an :class:`UncertaintyModel`.

Every bound is conservative: sums of magnitudes (triangle inequality), worst cases over the box of
relative errors, and closed-form envelopes that dominate the exact responses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product

import numpy as np
from scipy import integrate

from fieldassembly.errors import UncertaintyError
from fieldassembly.physics.closed_form import (
    PAPER_PROFILE,
    centering,
    first_order_response,
    push_distance,
    rotation_angle,
    slowest_decay_rate,
)
from fieldassembly.physics.fields.profiles import Profile
from fieldassembly.validators import cone_half_angle, nonnegative, number, positive, relative_error

__all__ = [
    "UncertaintyModel",
    "Contribution",
    "RotationError",
    "rotation_error",
    "PushError",
    "push_error",
    "CenteringResidual",
    "centering_residual",
    "CurlDrift",
    "curl_drift",
    "UncertaintySources",
    "PropagatedUncertainty",
    "combine_contributions",
    "propagate_uncertainty",
]


# ----------------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class UncertaintyModel:
    """Position, orientation and velocity-direction uncertainty at the start of the final push.

    Parameters
    ----------
    position_uncertainty : float
        ``r``, radius of the disk around the nominal reference point, length units, >= 0.
    orientation_uncertainty : float
        ``phi``, half-width of the interval of P1's angle, radians, in ``[0, pi]``.
    velocity_uncertainty : float
        ``eps``, half-angle of the velocity cone about the commanded direction, radians, in
        ``[0, pi/2)``.
    friction : float
        ``mu``, Coulomb coefficient of the contacts in C-space, >= 0 (0: frictionless).

    Raises
    ------
    UncertaintyError
        For negative or non-finite values, ``phi > pi`` or ``eps >= pi/2``.

    Examples
    --------
    >>> UncertaintyModel(0.01, 0.02, 0.1).friction_angle
    0.0
    """

    position_uncertainty: float = 0.0
    orientation_uncertainty: float = 0.0
    velocity_uncertainty: float = 0.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        where = "UncertaintyModel"
        r = nonnegative(self.position_uncertainty, f"{where}.position_uncertainty (r)", UncertaintyError)
        phi = nonnegative(self.orientation_uncertainty, f"{where}.orientation_uncertainty (phi)", UncertaintyError)
        if phi > math.pi:
            raise UncertaintyError(
                f"{where}.orientation_uncertainty (phi): expected a half-width in [0, pi], got {phi!r}"
            )
        eps = cone_half_angle(self.velocity_uncertainty, f"{where}.velocity_uncertainty (eps)", UncertaintyError)
        mu = nonnegative(self.friction, f"{where}.friction (mu)", UncertaintyError)
        object.__setattr__(self, "position_uncertainty", r)
        object.__setattr__(self, "orientation_uncertainty", phi)
        object.__setattr__(self, "velocity_uncertainty", eps)
        object.__setattr__(self, "friction", mu)

    @property
    def friction_angle(self) -> float:
        """Half-angle of the friction cone, ``atan(mu)``."""
        return math.atan(self.friction)


@dataclass(frozen=True)
class Contribution:
    """What one source adds to ``r`` (length), ``phi`` and ``eps`` (radians)."""

    source: str
    position: float = 0.0
    orientation: float = 0.0
    velocity: float = 0.0


# ----------------------------------------------------------------------------------------------
# Closed-form laws with relative errors
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RotationError:
    """Range of the turn under a curl whose beta and k are known only to a relative error.

    Attributes
    ----------
    nominal, smallest, largest : float
        The turn beta G / k at the nominal parameters and its extremes over the error box (rad).
    bound : float
        ``max |turn - nominal|`` over the box (rad).
    """

    nominal: float
    smallest: float
    largest: float
    bound: float


def _law_range(law, magnitude: float, damping: float, magnitude_error: float, damping_error: float,
               profile: Profile) -> tuple[float, float, float]:
    # m G / k is monotone in m (increasing) and in k (decreasing), so its extremes over the box
    # [m (1 ± e_m)] x [k (1 ± e_k)] are at two opposite corners (eqs. 15 and 17).
    nominal = law(magnitude, damping, profile)
    corners = [law(magnitude * (1 + sm * magnitude_error), damping * (1 + sk * damping_error), profile)
               for sm in (-1, 1) for sk in (-1, 1)]
    return nominal, min(corners), max(corners)


def rotation_error(beta: float, damping: float, *, beta_relative_error: float = 0.0,
                   damping_relative_error: float = 0.0, profile: Profile = PAPER_PROFILE) -> RotationError:
    """Bound the error of the turn theta = beta G / k (eq. 15) for relative errors on beta and k.

    Parameters
    ----------
    beta : float
        Curl magnitude (signed: the sign gives the turning sense).
    damping : float
        k, > 0.
    beta_relative_error, damping_relative_error : float
        ``|beta_true / beta - 1|`` and ``|k_true / k - 1|`` bounds, in ``[0, 1)``.
    profile : Profile
        Time profile of the curl (its integral G enters the law).

    Returns
    -------
    RotationError
        With ``bound = |theta| (e_beta + e_k) / (1 - e_k)`` (the worse corner).

    Examples
    --------
    >>> round(rotation_error(1.651163, 0.3, beta_relative_error=0.01).bound, 6)  # pi * 0.01
    0.031416
    """
    eb = relative_error(beta_relative_error, "rotation_error.beta_relative_error", UncertaintyError)
    ek = relative_error(damping_relative_error, "rotation_error.damping_relative_error", UncertaintyError)
    beta = number(beta, "rotation_error.beta", UncertaintyError)
    damping = positive(damping, "rotation_error.damping", UncertaintyError)
    nominal, lo, hi = _law_range(rotation_angle, beta, damping, eb, ek, profile)
    return RotationError(nominal, lo, hi, max(hi - nominal, nominal - lo))


@dataclass(frozen=True)
class PushError:
    """Range of the slide d = gamma G / k (eq. 17) under relative errors on gamma and k."""

    nominal: float
    smallest: float
    largest: float
    bound: float


def push_error(gamma: float, damping: float, *, gamma_relative_error: float = 0.0,
               damping_relative_error: float = 0.0, profile: Profile = PAPER_PROFILE) -> PushError:
    """Bound the error of the slide d = gamma G / k (eq. 17) for relative errors on gamma and k.

    Parameters and the corner argument are those of :func:`rotation_error`.

    Examples
    --------
    >>> e = push_error(0.3, 0.3, gamma_relative_error=0.02)
    >>> round(e.nominal, 6), round(e.bound, 6)  # d = G = pi/2 - 1, bound 2 % of it
    (0.570796, 0.011416)
    """
    eg = relative_error(gamma_relative_error, "push_error.gamma_relative_error", UncertaintyError)
    ek = relative_error(damping_relative_error, "push_error.damping_relative_error", UncertaintyError)
    gamma = number(gamma, "push_error.gamma", UncertaintyError)
    damping = positive(damping, "push_error.damping", UncertaintyError)
    nominal, lo, hi = _law_range(push_distance, gamma, damping, eg, ek, profile)
    return PushError(nominal, lo, hi, max(hi - nominal, nominal - lo))


# ----------------------------------------------------------------------------------------------
# Finite-time centering
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CenteringResidual:
    """What a radial field leaves after a finite time, from rest at offset ``|x0| <= initial_offset``.

    Attributes
    ----------
    position : float
        Bound on ``|x(t)|``, the distance of the centroid from the field center.
    velocity : float
        Bound on ``|x'(t)|``.
    coast : float
        Bound on the further slide ``rho |x'| / k`` if every field is switched off at ``t``.
    decay_rate : float
        The smallest slow-mode rate ``s`` over the error box, used by the envelopes.
    nominal_position : float
        ``|x(t)|`` from :func:`fieldassembly.physics.closed_form.centering` at the nominal parameters.
    """

    position: float
    velocity: float
    coast: float
    decay_rate: float
    nominal_position: float

    @property
    def bound(self) -> float:
        """``position + coast``: the offset if the part is left to coast after ``t``."""
        return self.position + self.coast


def centering_residual(initial_offset: float, duration: float, density: float, damping: float,
                       stiffness: float = 1.0, *, stiffness_relative_error: float = 0.0,
                       damping_relative_error: float = 0.0) -> CenteringResidual:
    """Bound the offset and speed left by centering with ``rho x'' + k x' + beta x = 0`` (eq. 8).

    Parameters
    ----------
    initial_offset : float
        Bound on the initial distance of the centroid from the field center, >= 0. The part starts
        at rest (section 3.1).
    duration : float
        Time the radial field acts, >= 0.
    density, damping, stiffness : float
        rho, k and the radial stiffness beta (the paper uses beta = 1), all > 0.
    stiffness_relative_error, damping_relative_error : float
        Relative errors on beta and k, in ``[0, 1)``.

    Notes
    -----
    The radial field is isotropic, so the 2-D offset moves along a line and obeys the scalar law.
    With ``a = k / (2 rho)``, ``w0² = beta / rho`` and ``s`` the slow rate (``a`` when
    ``a <= w0``, else ``a - sqrt(a² - w0²)``), every regime satisfies (derived here)::

        |x(t)| <= |x0| e^{-s t} (1 + s t)        |x'(t)| <= |x0| w0² t e^{-s t}

    Underdamped: ``|cos| <= 1`` and ``|sin(lam t)| <= lam t`` in the corrected eq. 9; critical:
    equality; overdamped: ``x = (f e^{-st} - s e^{-ft}) / (f - s) x0`` and
    ``(1 - e^{-ut}) / u <= t``. Both envelopes decrease with ``s``, and ``s`` is nondecreasing in
    ``w0`` and unimodal in ``a`` (peak at ``a = w0``), so the worst case over the error box is at
    ``w0_min`` and one end of the range of ``a``. When the whole box is underdamped the amplitude
    envelopes ``|x| <= |x0| e^{-a t} w0 / lam`` and ``|x'| <= |x0| e^{-a t} w0² / lam`` (with
    ``w0 / lam = 1 / sqrt(1 - a²/w0²)``, largest at ``a_max, w0_min``) are used where tighter.
    """
    x0 = nonnegative(initial_offset, "centering_residual.initial_offset", UncertaintyError)
    t = nonnegative(duration, "centering_residual.duration", UncertaintyError)
    rho = positive(density, "centering_residual.density", UncertaintyError)
    k = positive(damping, "centering_residual.damping", UncertaintyError)
    beta = positive(stiffness, "centering_residual.stiffness", UncertaintyError)
    eb = relative_error(stiffness_relative_error, "centering_residual.stiffness_relative_error", UncertaintyError)
    ek = relative_error(damping_relative_error, "centering_residual.damping_relative_error", UncertaintyError)
    a_range = (k * (1 - ek) / (2 * rho), k * (1 + ek) / (2 * rho))
    w0_min = math.sqrt(beta * (1 - eb) / rho)
    w0_sq_max = beta * (1 + eb) / rho
    s = min(slowest_decay_rate(2.0 * a, w0_min * w0_min) for a in a_range)
    position = x0 * math.exp(-s * t) * (1 + s * t)
    velocity = x0 * w0_sq_max * t * math.exp(-s * t)
    if a_range[1] < w0_min:
        # underdamped over the whole box: the sinusoid's amplitude envelope w0 / lam, largest at
        # a_max and w0_min, and decay at a_min
        amplitude = 1.0 / math.sqrt(1.0 - (a_range[1] / w0_min) ** 2)
        decay = x0 * math.exp(-a_range[0] * t) * amplitude
        position = min(position, decay)
        velocity = min(velocity, decay * math.sqrt(w0_sq_max))
    coast = rho * velocity / (k * (1 - ek))
    nominal = abs(float(centering(x0, t, rho, k, beta).position)) if x0 > 0 else 0.0
    return CenteringResidual(position, velocity, coast, s, nominal)


# ----------------------------------------------------------------------------------------------
# Curl drift of an off-center part
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CurlDrift:
    """Offset of the centroid from the field center after a curl acting off center.

    Attributes
    ----------
    first_order : float
        ``theta |z0|``: the slide under the frozen drift force ``beta S g(t) rot90(z0)``
        (docs/notes.md), from :func:`fieldassembly.physics.closed_form.first_order_response`. Exact only when
        the offset barely moves; reported for comparison.
    offset : float
        Bound on ``|c - o|`` at the end of ``duration``.
    speed : float
        Bound on ``|c'|`` at the end of ``duration``.
    coast : float
        Bound on the further excursion after ``duration`` (fields off, or the radial field alone).
    nominal_offset : float
        ``|c - o|`` at the end for the nominal parameters and the worst phase of the initial data.
    """

    first_order: float
    offset: float
    speed: float
    coast: float
    nominal_offset: float

    @property
    def bound(self) -> float:
        """``offset + coast``: the offset at the start of the next stage, whatever runs meanwhile."""
        return self.offset + self.coast


def _fundamental_matrix(beta: float, radial: float, damping: float, density: float, profile: Profile,
                        duration: float) -> np.ndarray:
    """Transition matrix of ``rho z'' + k z' = (i beta g(t) - beta_r) z`` over ``[0, duration]``.

    ``z = c - o`` as a complex number; ``i z`` is ``rot90(c - o)``. The equation is complex-linear,
    so ``[z, z'](T) = Phi [z, z'](0)`` with a complex 2×2 ``Phi``.
    """

    def rhs(t, y):
        m = y.reshape(2, 2)
        coupling = (1j * beta * float(profile(t)) - radial) / density
        out = np.empty_like(m)
        out[0] = m[1]
        out[1] = coupling * m[0] - (damping / density) * m[1]
        return out.ravel()

    cuts = sorted({0.0, duration, *(p for p in profile.breakpoints if 0.0 < p < duration)})
    y = np.eye(2, dtype=complex).ravel()
    for t0, t1 in zip(cuts[:-1], cuts[1:]):
        sol = integrate.solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-13)
        if not sol.success:
            raise UncertaintyError(f"curl_drift: the drift equation could not be integrated: {sol.message}")
        y = sol.y[:, -1]
    return y.reshape(2, 2)


def curl_drift(offset: float, beta: float, damping: float, density: float, duration: float, *,
               velocity: float = 0.0, profile: Profile = PAPER_PROFILE, radial_stiffness: float = 0.0,
               beta_relative_error: float = 0.0, damping_relative_error: float = 0.0) -> CurlDrift:
    """Bound the centroid's offset after a curl whose center misses the centroid.

    Parameters
    ----------
    offset : float
        Bound on the initial ``|c - o|`` (the centering residual), >= 0.
    beta : float
        Curl magnitude.
    damping, density : float
        k and rho, > 0.
    duration : float
        Time from the start of the curl to the start of the next stage, > 0.
    velocity : float
        Bound on the initial centroid speed (the centering residual speed), >= 0.
    profile : Profile
        Time profile of the curl.
    radial_stiffness : float
        Stiffness of a radial field about the same center kept on during the rotation (0: none).
        It adds no torque and damps the drift (docs/notes.md).
    beta_relative_error, damping_relative_error : float
        Relative errors on beta (applied to both the curl and the radial stiffness) and on k.

    Notes
    -----
    The drift force ``F = beta S g(t) rot90(c - o)`` (docs/notes.md) and the per-area damping give
    ``rho z'' + k z' = (i beta g - beta_r) z`` for ``z = c - o``. This has no elementary closed form
    (a Mathieu-like equation), so its transition matrix is integrated (DOP853, rtol 1e-11). Being
    complex-linear, ``|z(T)| <= |Phi_00| |z0| + |Phi_01| |z0'|`` exactly for the worst phases. The
    bound is the largest over the corners, edge midpoints and center of the relative-error box
    (3³ points). This part is numerical, not a proof: the drift is smooth in the parameters, and on
    15 × 15 grids around the paper's values (with and without the radial hold, ±10 %) its maximum
    sat on the 3 × 3 grid. The coast after ``T`` is ``rho |z'| / k`` with the fields
    off, and ``sqrt(|z|² + rho |z'|² / beta_r)`` (energy) with the radial field still on; the
    larger is used.
    """
    z0 = nonnegative(offset, "curl_drift.offset", UncertaintyError)
    v0 = nonnegative(velocity, "curl_drift.velocity", UncertaintyError)
    beta = number(beta, "curl_drift.beta", UncertaintyError)
    k = positive(damping, "curl_drift.damping", UncertaintyError)
    rho = positive(density, "curl_drift.density", UncertaintyError)
    t_end = positive(duration, "curl_drift.duration", UncertaintyError)
    radial = nonnegative(radial_stiffness, "curl_drift.radial_stiffness", UncertaintyError)
    eb = relative_error(beta_relative_error, "curl_drift.beta_relative_error", UncertaintyError)
    ek = relative_error(damping_relative_error, "curl_drift.damping_relative_error", UncertaintyError)

    first = first_order_response(abs(beta) * z0, t_end, rho, k, profile)
    worst_offset = worst_speed = worst_total = 0.0
    nominal_offset = 0.0
    for fb, fk in product((-1.0, 0.0, 1.0), repeat=2):
        for fr in (-1.0, 0.0, 1.0) if radial > 0 else (0.0,):
            b = beta * (1 + fb * eb)
            kk = k * (1 + fk * ek)
            br = radial * (1 + fr * eb)
            phi = _fundamental_matrix(b, br, kk, rho, profile, t_end)
            z_end = abs(phi[0, 0]) * z0 + abs(phi[0, 1]) * v0
            v_end = abs(phi[1, 0]) * z0 + abs(phi[1, 1]) * v0
            total = z_end + rho * v_end / kk
            if br > 0:
                total = max(total, math.sqrt(z_end * z_end + rho * v_end * v_end / br))
            worst_offset = max(worst_offset, z_end)
            worst_speed = max(worst_speed, v_end)
            worst_total = max(worst_total, total)
            if fb == fk == fr == 0.0:
                nominal_offset = z_end
    return CurlDrift(float(abs(first.displacement)), worst_offset, worst_speed, worst_total - worst_offset,
                     nominal_offset)


# ----------------------------------------------------------------------------------------------
# Putting the sources together
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class UncertaintySources:
    """The explicit numbers from which :func:`propagate_uncertainty` builds the model.

    Parameters
    ----------
    damping : float
        k of every stage, > 0.
    density_inserting, density_inserted : float
        rho of P1 and P2.
    initial_offset_inserting, initial_offset_inserted : float
        Bounds on each part's initial distance from its radial field's center (length).
    centering_duration : float
        How long the radial fields act before the curls start.
    curl_beta_inserting, curl_beta_inserted : float
        The planned curl magnitudes (signed).
    rotation_duration : float
        Time from the start of the curls to the start of the final push, > 0.
    lever_arm : float
        Distance from P2's centroid to P1's reference point at the start of the final push. A turn
        error of P2 by ``a`` moves P1 relative to P2 by ``2 L sin(a/2)``.
    radial_stiffness : float
        beta of the centering fields (the paper uses 1).
    hold_radial_during_rotation : bool
        Whether the radial fields stay on during the curls.
    rotation_profile, push_profile : Profile
        Time profiles of the curls and of the pushes.
    vertical_push_gamma : float
        Magnitude of the vertical push of an asymmetric pair (0: none). Its distance error is
        lateral to the final push, so it adds to ``r``.
    sensing_error_inserting, sensing_error_inserted : float
        Bounds on the error of the sensed initial angles (rad).
    beta_relative_error, gamma_relative_error, damping_relative_error : float
        Relative errors on the field magnitudes and on k, in ``[0, 1)``.
    push_direction_error : float
        Bound on the error of the push field's direction (rad); adds to ``eps``.
    friction : float
        Coulomb coefficient of the contacts, copied into the model.
    """

    damping: float
    density_inserting: float
    density_inserted: float
    initial_offset_inserting: float
    initial_offset_inserted: float
    centering_duration: float
    curl_beta_inserting: float
    curl_beta_inserted: float
    rotation_duration: float
    lever_arm: float
    radial_stiffness: float = 1.0
    hold_radial_during_rotation: bool = True
    rotation_profile: Profile = field(default=PAPER_PROFILE)
    push_profile: Profile = field(default=PAPER_PROFILE)
    vertical_push_gamma: float = 0.0
    sensing_error_inserting: float = 0.0
    sensing_error_inserted: float = 0.0
    beta_relative_error: float = 0.0
    gamma_relative_error: float = 0.0
    damping_relative_error: float = 0.0
    push_direction_error: float = 0.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        where = "UncertaintySources"
        for name in ("damping", "density_inserting", "density_inserted", "rotation_duration",
                     "radial_stiffness"):
            object.__setattr__(self, name, positive(getattr(self, name), f"{where}.{name}", UncertaintyError))
        for name in ("initial_offset_inserting", "initial_offset_inserted", "centering_duration",
                     "lever_arm", "sensing_error_inserting", "sensing_error_inserted",
                     "push_direction_error", "friction"):
            object.__setattr__(self, name, nonnegative(getattr(self, name), f"{where}.{name}", UncertaintyError))
        for name in ("beta_relative_error", "gamma_relative_error", "damping_relative_error"):
            object.__setattr__(self, name, relative_error(getattr(self, name), f"{where}.{name}", UncertaintyError))
        for name in ("curl_beta_inserting", "curl_beta_inserted", "vertical_push_gamma"):
            object.__setattr__(self, name, number(getattr(self, name), f"{where}.{name}", UncertaintyError))


@dataclass(frozen=True)
class PropagatedUncertainty:
    """The model at the start of the final push and the share of each source.

    Attributes
    ----------
    model : UncertaintyModel
    contributions : tuple of Contribution
        One per source; their sums are the model's ``r``, ``phi`` and ``eps``.
    offset_inserting, offset_inserted : float
        Bounds on each part's centroid offset from its field center at the start of the push.
    orientation_error_inserting, orientation_error_inserted : float
        Bounds on each part's angle error (sensing plus rotation law).
    """

    model: UncertaintyModel
    contributions: tuple[Contribution, ...]
    offset_inserting: float
    offset_inserted: float
    orientation_error_inserting: float
    orientation_error_inserted: float


def combine_contributions(contributions, friction: float = 0.0) -> UncertaintyModel:
    """Sum contributions into a model (triangle inequality for ``r``, sums of angles otherwise).

    Raises
    ------
    UncertaintyError
        When the summed cone reaches pi/2 (the message lists the largest contributions).
    """
    contributions = tuple(contributions)
    r = sum(c.position for c in contributions)
    phi = sum(c.orientation for c in contributions)
    eps = sum(c.velocity for c in contributions)
    if eps >= math.pi / 2:
        parts = ", ".join(f"{c.source}: {c.velocity:.4g}" for c in contributions if c.velocity > 0)
        raise UncertaintyError(
            f"propagated velocity cone: expected a half-angle below pi/2, got {eps:.6g} rad from {parts}"
        )
    return UncertaintyModel(r, min(phi, math.pi), eps, friction)


def _chord(lever_arm: float, angle: float) -> float:
    return 2.0 * lever_arm * math.sin(min(angle, math.pi) / 2.0)


def propagate_uncertainty(sources: UncertaintySources) -> PropagatedUncertainty:
    """Propagate sensing, parameter and finite-time errors to the start of the final push.

    Returns
    -------
    PropagatedUncertainty
        ``phi`` = P1's angle error + P2's angle error (each: sensing error + rotation-law error);
        ``r`` = both parts' offsets from their field centers (centering residual, then curl drift
        and coast) + the vertical push's distance error + ``2 L sin(a2/2)`` for P2's angle error
        ``a2``, which turns P1's place about P2's centroid; ``eps`` = push direction error + ``a2``,
        which turns the push direction seen from P2.

    Notes
    -----
    The sensed angle sets the planned turn, so a sensing error passes unchanged to the final
    angle; the rotation law adds :func:`rotation_error`. Splitting ``2 L sin((a + b)/2)`` into
    ``2 L sin(a/2) + 2 L sin(b/2)`` is conservative (sine is subadditive on [0, pi]).
    """
    s = sources
    contributions: list[Contribution] = []
    rot = {
        name: rotation_error(beta, s.damping, beta_relative_error=s.beta_relative_error,
                             damping_relative_error=s.damping_relative_error, profile=s.rotation_profile)
        for name, beta in (("inserting", s.curl_beta_inserting), ("inserted", s.curl_beta_inserted))
    }
    contributions.append(Contribution(
        "sensing error on the initial angles",
        position=_chord(s.lever_arm, s.sensing_error_inserted),
        orientation=s.sensing_error_inserting + s.sensing_error_inserted,
        velocity=s.sensing_error_inserted,
    ))
    contributions.append(Contribution(
        "rotation law (relative errors on beta and k)",
        position=_chord(s.lever_arm, rot["inserted"].bound),
        orientation=rot["inserting"].bound + rot["inserted"].bound,
        velocity=rot["inserted"].bound,
    ))
    radial = s.radial_stiffness if s.hold_radial_during_rotation else 0.0
    offsets = {}
    for name, density, x0, beta in (
        ("inserting", s.density_inserting, s.initial_offset_inserting, s.curl_beta_inserting),
        ("inserted", s.density_inserted, s.initial_offset_inserted, s.curl_beta_inserted),
    ):
        residual = centering_residual(x0, s.centering_duration, density, s.damping, s.radial_stiffness,
                                      stiffness_relative_error=s.beta_relative_error,
                                      damping_relative_error=s.damping_relative_error)
        common = dict(velocity=residual.velocity, profile=s.rotation_profile, radial_stiffness=radial,
                      beta_relative_error=s.beta_relative_error,
                      damping_relative_error=s.damping_relative_error)
        without_curl = curl_drift(residual.position, 0.0, s.damping, density, s.rotation_duration, **common)
        with_curl = curl_drift(residual.position, beta, s.damping, density, s.rotation_duration, **common)
        offsets[name] = max(with_curl.bound, without_curl.bound)
        contributions.append(Contribution(f"finite-time centering residual ({name})",
                                          position=without_curl.bound))
        contributions.append(Contribution(f"off-center curl drift ({name})",
                                          position=max(with_curl.bound - without_curl.bound, 0.0)))
    if s.vertical_push_gamma != 0.0:
        vertical = push_error(s.vertical_push_gamma, s.damping, gamma_relative_error=s.gamma_relative_error,
                              damping_relative_error=s.damping_relative_error, profile=s.push_profile)
        contributions.append(Contribution("vertical push distance (relative errors on gamma and k)",
                                          position=vertical.bound))
    if s.push_direction_error > 0.0:
        contributions.append(Contribution("push field direction", velocity=s.push_direction_error))
    model = combine_contributions(contributions, s.friction)
    return PropagatedUncertainty(
        model=model,
        contributions=tuple(contributions),
        offset_inserting=offsets["inserting"],
        offset_inserted=offsets["inserted"],
        orientation_error_inserting=s.sensing_error_inserting + rot["inserting"].bound,
        orientation_error_inserted=s.sensing_error_inserted + rot["inserted"].bound,
    )
