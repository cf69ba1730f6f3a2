"""The uncertainty model and the propagation of its sources to the start of the final push."""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest

from fieldassembly import Part, UncertaintyError, simulate
from fieldassembly.physics.closed_form import centering
from fieldassembly.physics.fields.affine import Curl, Radial
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.studies.uncertainty import (
    Contribution,
    UncertaintyModel,
    UncertaintySources,
    centering_residual,
    combine_contributions,
    curl_drift,
    propagate_uncertainty,
    push_error,
    rotation_error,
)

PAPER_BETA = 1.651163  # turns by pi at k = 0.3 (paper, section 3.2; docs/notes.md)
PAPER_K = 0.3


# ----------------------------------------------------------------------------------------------
# The model and its validation
# ----------------------------------------------------------------------------------------------


def test_model_takes_its_ranges_as_documented_and_its_friction_cone_by_hand():
    # the docstring's ranges: r >= 0, phi in [0, pi] (closed: any angle at all), eps in [0, pi/2)
    # (open: a cone of pi/2 has directions that do not advance); the ends inside are taken as given
    below_half_pi = math.nextafter(math.pi / 2, 0.0)
    edge = UncertaintyModel(0, math.pi, below_half_pi, 0)
    assert (edge.position_uncertainty, edge.orientation_uncertainty, edge.velocity_uncertainty) == \
        (0.0, math.pi, below_half_pi)
    for name, value in [("orientation_uncertainty", math.nextafter(math.pi, 4.0)),
                        ("velocity_uncertainty", math.pi / 2)]:
        with pytest.raises(UncertaintyError, match=name):
            UncertaintyModel(**{name: value})
    # numpy and integer values are kept as Python floats: the model goes into report.json
    model = UncertaintyModel(np.float32(0.25), np.int64(0), 0.125, 1)
    assert all(type(v) is float for v in (model.position_uncertainty, model.orientation_uncertainty,
                                          model.velocity_uncertainty, model.friction))
    assert model.position_uncertainty == 0.25
    with pytest.raises(AttributeError):  # frozen
        model.friction = 2.0
    # the Coulomb cone by hand: at its edge the tangential force is mu times the normal one, so its
    # half-angle phi has tan(phi) = mu: mu = 1 gives pi/4, mu = sqrt(3) gives pi/3, mu = 0 no cone
    assert model.friction_angle == pytest.approx(math.pi / 4, rel=1e-15)
    assert UncertaintyModel(friction=math.sqrt(3.0)).friction_angle == pytest.approx(math.pi / 3, rel=1e-15)
    assert UncertaintyModel().friction_angle == 0.0


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(position_uncertainty=-0.1), ["position_uncertainty", ">= 0", "-0.1"]),
        (dict(orientation_uncertainty=-0.01), ["orientation_uncertainty", ">= 0"]),
        (dict(orientation_uncertainty=4.0), ["orientation_uncertainty", "[0, pi]", "4.0"]),
        (dict(velocity_uncertainty=-0.2), ["velocity_uncertainty", ">= 0"]),
        (dict(velocity_uncertainty=math.pi / 2), ["velocity_uncertainty", "[0, pi/2)"]),
        (dict(velocity_uncertainty=2.0), ["velocity_uncertainty", "pi/2 or wider"]),
        (dict(friction=-1.0), ["friction", ">= 0"]),
        (dict(position_uncertainty=float("nan")), ["position_uncertainty", "finite"]),
        (dict(position_uncertainty="abc"), ["position_uncertainty", "expected a finite number >= 0", "'abc'"]),
    ],
)
def test_model_rejects_bad_values(kwargs, words):
    with pytest.raises(UncertaintyError) as info:
        UncertaintyModel(**kwargs)
    for word in words:
        assert word in str(info.value)


# ----------------------------------------------------------------------------------------------
# Closed-form laws with relative errors
# ----------------------------------------------------------------------------------------------


def test_rotation_error_at_the_paper_example():
    err = rotation_error(PAPER_BETA, PAPER_K, beta_relative_error=0.02, damping_relative_error=0.03)
    # eq. 15: theta = beta G / k = pi; extremes at beta (1 ± 0.02), k (1 ∓ 0.03) (hand derivation)
    assert err.nominal == pytest.approx(math.pi, abs=1e-6)
    assert err.largest == pytest.approx(err.nominal * 1.02 / 0.97, rel=1e-12)
    assert err.smallest == pytest.approx(err.nominal * 0.98 / 1.03, rel=1e-12)
    assert err.bound == pytest.approx(err.nominal * 0.05 / 0.97, rel=1e-12)


def test_rotation_error_is_symmetric_in_the_turning_sense():
    cw = rotation_error(-PAPER_BETA, PAPER_K, beta_relative_error=0.02)
    ccw = rotation_error(PAPER_BETA, PAPER_K, beta_relative_error=0.02)
    assert cw.bound == pytest.approx(ccw.bound, rel=1e-14)
    assert cw.largest == pytest.approx(-ccw.smallest, rel=1e-14)


def test_push_error_uses_the_time_scaled_profile():
    err = push_error(0.5, PAPER_K, gamma_relative_error=0.1, profile=FadeOut(tau=2.0))
    # eq. 17 with G = tau (pi/2 - 1) (docs/notes.md): d = gamma tau (pi/2 - 1) / k
    assert err.nominal == pytest.approx(0.5 * 2.0 * (math.pi / 2 - 1) / PAPER_K, rel=1e-14)
    assert err.bound == pytest.approx(0.1 * err.nominal, rel=1e-12)


@pytest.mark.parametrize("name, value, words", [
    ("beta_relative_error", 1.0, ["beta_relative_error", "[0, 1)"]),
    ("damping_relative_error", -0.1, ["damping_relative_error", ">= 0"]),
])
def test_relative_errors_are_validated(name, value, words):
    with pytest.raises(UncertaintyError) as info:
        rotation_error(PAPER_BETA, PAPER_K, **{name: value})
    for word in words:
        assert word in str(info.value)


def test_laws_reject_a_zero_damping():
    with pytest.raises(UncertaintyError, match=r"damping: expected a finite number > 0, got 0"):
        push_error(1.0, 0.0)


# ----------------------------------------------------------------------------------------------
# Finite-time centering
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("density, damping, stiffness", [
    (1.0, 0.3, 1.0),   # underdamped, the paper's example
    (1.0, 2.0, 1.0),   # critically damped
    (1.0, 5.0, 1.0),   # overdamped
    (2.0, 2.6, 1.0),   # the box straddles critical damping
])
def test_centering_residual_dominates_the_exact_response_over_the_error_box(density, damping, stiffness):
    errors = 0.1
    grid = np.linspace(1 - errors, 1 + errors, 7)
    for t in (0.0, 0.7, 3.0, 9.0, 25.0):
        bound = centering_residual(1.0, t, density, damping, stiffness, stiffness_relative_error=errors,
                                   damping_relative_error=errors)
        # reference: the closed form of docs/notes.md correction 1 on a grid of the parameter box
        worst_x = worst_v = 0.0
        for fk in grid:
            for fb in grid:
                r = centering(1.0, t, density, damping * fk, stiffness * fb)
                worst_x = max(worst_x, abs(float(r.position)))
                worst_v = max(worst_v, abs(float(r.velocity)))
        # 1e-14: round-off of the closed form (its velocity at t = 0 comes out as 2e-16)
        assert bound.position >= worst_x * (1 - 1e-12) - 1e-14
        assert bound.velocity >= worst_v * (1 - 1e-12) - 1e-14
        assert bound.nominal_position == pytest.approx(abs(float(centering(1.0, t, density, damping,
                                                                            stiffness).position)), abs=1e-15)


def test_centering_residual_is_tight_when_underdamped():
    bound = centering_residual(1.0, 10.0, 1.0, PAPER_K, 1.0)
    a = PAPER_K / 2
    lam = math.sqrt(1 - a * a)
    # amplitude envelope of the corrected eq. 9: e^{-a t} w0 / lam (hand derivation)
    assert bound.position == pytest.approx(math.exp(-a * 10.0) / lam, rel=1e-12)
    assert bound.coast == pytest.approx(bound.velocity / PAPER_K, rel=1e-12)


# ----------------------------------------------------------------------------------------------
# Curl drift of an off-center part
# ----------------------------------------------------------------------------------------------

SQUARE = Part([[-1, -1], [1, -1], [1, 1], [-1, 1]], name="square")


@pytest.mark.parametrize("radial", [0.0, 1.0])
def test_curl_drift_matches_the_full_simulation(radial):
    offset, duration = 0.05, 6.0
    field = Curl(beta=PAPER_BETA, profile=FadeOut())
    if radial:
        field = field + Radial(beta=radial)
    run = simulate(SQUARE, field, (offset, 0.0, 0.0), damping=PAPER_K, duration=duration)
    drift = curl_drift(offset, PAPER_BETA, PAPER_K, SQUARE.density, duration, radial_stiffness=radial)
    # reference: the rigid-body integrator of fieldassembly.physics.dynamics with the exact affine resultants
    assert drift.nominal_offset == pytest.approx(float(np.hypot(*run.centroids[-1])), rel=1e-7)
    assert drift.offset == pytest.approx(drift.nominal_offset, rel=1e-12)


def test_curl_drift_bound_covers_every_corner_of_the_error_box():
    offset, duration, errors = 0.05, 6.0, 0.05
    drift = curl_drift(offset, PAPER_BETA, PAPER_K, 1.0, duration, beta_relative_error=errors,
                       damping_relative_error=errors)
    for fb in (1 - errors, 1 + errors):
        for fk in (1 - errors, 1 + errors):
            run = simulate(SQUARE, Curl(beta=PAPER_BETA * fb, profile=FadeOut()), (offset, 0.0, 0.0),
                           damping=PAPER_K * fk, duration=duration)
            assert np.hypot(*run.centroids[-1]) <= drift.offset * (1 + 1e-9)
            speed = np.hypot(*run.velocities[-1][:2])
            assert speed <= drift.speed * (1 + 1e-9)


def test_curl_drift_first_order_is_the_frozen_drift_push():
    # docs/notes.md: F = beta S g(t) rot90(c - o); frozen at |c - o| = z0 it is a push of magnitude
    # beta z0, which slides beta z0 G / k = theta z0 = pi z0 (eq. 17)
    drift = curl_drift(0.02, PAPER_BETA, PAPER_K, 1.0, 80.0)
    assert drift.first_order == pytest.approx(math.pi * 0.02, rel=1e-6)


def test_curl_drift_of_a_centered_part_at_rest_is_zero():
    drift = curl_drift(0.0, PAPER_BETA, PAPER_K, 1.0, 5.0)
    assert drift.bound == 0.0 and drift.first_order == 0.0


def test_a_radial_field_during_rotation_damps_the_drift():
    free = curl_drift(0.05, PAPER_BETA, PAPER_K, 1.0, 8.0)
    held = curl_drift(0.05, PAPER_BETA, PAPER_K, 1.0, 8.0, radial_stiffness=1.0)
    assert held.offset < 0.5 * free.offset


# ----------------------------------------------------------------------------------------------
# Combining the sources
# ----------------------------------------------------------------------------------------------


def _sources(**overrides) -> UncertaintySources:
    values = dict(
        damping=PAPER_K, density_inserting=1.0, density_inserted=1.0,
        initial_offset_inserting=2.0, initial_offset_inserted=2.0, centering_duration=40.0,
        curl_beta_inserting=PAPER_BETA, curl_beta_inserted=-0.5 * PAPER_BETA, rotation_duration=8.0,
        lever_arm=3.0, sensing_error_inserting=0.01, sensing_error_inserted=0.02,
        beta_relative_error=0.01, damping_relative_error=0.01, push_direction_error=0.05,
    )
    values.update(overrides)
    return UncertaintySources(**values)


def _simulated_turn(beta: float, damping: float) -> float:
    """The total turn of the centered square under the paper's curl: simulated while the curl is on, then
    the free decay's remaining turn rho omega / k (theta'' = -(k/rho) theta', hand derivation)."""
    run = simulate(SQUARE, Curl(beta, profile=FadeOut()), (0.0, 0.0, 0.0), damping=damping, duration=math.pi / 2)
    return float(run.final_state[2] + SQUARE.density * run.final_state[5] / damping)


def _simulated_offset(beta: float, stiffness_factor: float, damping: float) -> float:
    """The centroid's distance from the field center after the centering (40) and the rotation (8), simulated.

    The square starts at rest 2 from the center (the sources' initial offset); the radial field is
    isotropic and the drift equation complex-linear, so the distance does not depend on the direction.
    """
    centred = simulate(SQUARE, Radial(stiffness_factor), (2.0, 0.0, 0.0), damping=damping, duration=40.0)
    s = centred.final_state
    rotated = simulate(SQUARE, Curl(beta * stiffness_factor, profile=FadeOut()) + Radial(stiffness_factor),
                       tuple(s[:3]), damping=damping, duration=8.0, velocity=tuple(s[3:]))
    return float(np.hypot(*rotated.centroids[-1]))


@pytest.mark.slow
def test_propagated_model_is_the_worst_case_of_simulated_runs_over_the_error_box():
    """Brute force over the corners of the error box, each run simulated.

    The box: sensing errors ±0.01 (P1) and ±0.02 (P2), each curl's and radial field's gain ±1 %
    (independent per half plane), the damping ±1 % (shared), the push direction ±0.05. A part's angle
    error is its simulated turn minus the planned one, minus the sensing error (the turn is planned
    from the sensed angle). Section 4.1 makes P2's errors P1's: phi is the worst |a1 - a2|, eps the
    worst |push direction error - a2|, and P1's place relative to P2 moves by the chord 2 L sin(|a2|/2)
    plus both centroids' offsets, which the worst initial directions line up with the chord.
    """
    result = propagate_uncertainty(_sources())
    model = result.model
    nominal = {"inserting": PAPER_BETA, "inserted": -0.5 * PAPER_BETA}
    # eq. 15: the planned turn beta (pi - 2) / (2 k)
    planned = {role: beta * (math.pi - 2) / (2 * PAPER_K) for role, beta in nominal.items()}
    sensing = {"inserting": 0.01, "inserted": 0.02}
    gains = (0.99, 1.01)
    phi = eps = r = 0.0
    for fk in gains:
        k = PAPER_K * fk
        turn_error = {role: {fb: _simulated_turn(nominal[role] * fb, k) - planned[role] for fb in gains}
                      for role in nominal}
        offset = {role: {fb: _simulated_offset(nominal[role], fb, k) for fb in gains} for role in nominal}
        for f1, f2 in product(gains, gains):
            for e1, e2 in product((-1, 1), (-1, 1)):
                a1 = turn_error["inserting"][f1] - e1 * sensing["inserting"]
                a2 = turn_error["inserted"][f2] - e2 * sensing["inserted"]
                phi = max(phi, abs(a1 - a2))
                eps = max(eps, 0.05 + abs(a2))
                r = max(r, 2 * 3.0 * math.sin(abs(a2) / 2) + offset["inserting"][f1] + offset["inserted"][f2])
    # phi and eps: the corners attain the bound (the turns are linear in beta / k), so they agree to the
    # simulations' accuracy (turns to 1e-9 rad)
    assert model.orientation_uncertainty == pytest.approx(phi, abs=1e-8)
    assert model.velocity_uncertainty == pytest.approx(eps, abs=1e-8)
    # r: a bound (envelopes of the residuals, sums of magnitudes); it holds, and it is loose by less than 15 %
    # here (measured 10.6 %: the centering and drift envelopes, and the coast after the rotation, which the
    # bound covers and these end-of-stage offsets do not)
    assert r <= model.position_uncertainty <= 1.15 * r


@pytest.mark.slow
def test_propagated_offset_covers_a_simulated_centering_and_rotation():
    sources = _sources(initial_offset_inserting=1.0, centering_duration=20.0, rotation_duration=8.0,
                       beta_relative_error=0.0, damping_relative_error=0.0)
    result = propagate_uncertainty(sources)
    # reference: the full simulation of the stages for the worst initial direction (any, by symmetry)
    centred = simulate(SQUARE, Radial(beta=1.0), (1.0, 0.0, 0.0), damping=PAPER_K, duration=20.0)
    state = centred.final_state
    rotated = simulate(SQUARE, Curl(beta=PAPER_BETA, profile=FadeOut()) + Radial(beta=1.0),
                       (state[0], state[1], state[2]), damping=PAPER_K, duration=8.0,
                       velocity=(state[3], state[4], state[5]))
    assert np.hypot(*rotated.centroids[-1]) <= result.offset_inserting


def test_propagation_refuses_a_cone_of_pi_over_two():
    with pytest.raises(UncertaintyError) as info:
        propagate_uncertainty(_sources(push_direction_error=1.6))
    message = str(info.value)
    assert "below pi/2" in message and "push field direction" in message


def test_combining_without_sources_gives_a_zero_model():
    assert combine_contributions([], 0.2) == UncertaintyModel(0.0, 0.0, 0.0, 0.2)
    summed = combine_contributions([Contribution("a", 0.1, 0.2, 0.3), Contribution("b", 0.1, 0.0, 0.1)])
    assert (summed.position_uncertainty, summed.velocity_uncertainty) == (pytest.approx(0.2), pytest.approx(0.4))


@pytest.mark.parametrize("name, value, words", [
    ("damping", 0.0, ["UncertaintySources.damping", "> 0"]),
    ("lever_arm", -1.0, ["UncertaintySources.lever_arm", ">= 0"]),
    ("gamma_relative_error", 1.5, ["UncertaintySources.gamma_relative_error", "[0, 1)"]),
])
def test_sources_are_validated(name, value, words):
    with pytest.raises(UncertaintyError) as info:
        _sources(**{name: value})
    for word in words:
        assert word in str(info.value)
