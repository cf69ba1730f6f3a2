"""Squeeze functions, Goldberg's squeeze plans, and the comparison of the orientation strategies."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize

from fieldassembly import InvalidFieldError
from fieldassembly.geometry.polygons import hull_symmetry, rotational_symmetry
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.dynamics import IntegratorSettings, simulate
from fieldassembly.physics.fields.nonaffine import squeeze
from fieldassembly.studies.orientation import orientation_strategies, plan_squeezes, squeeze_function
from fieldassembly.studies.statics import PotentialModel, equilibria, potential_terms

SHAPES = reference_shapes()
FAST = IntegratorSettings(rtol=1e-9, atol=1e-11)
ROOT = Path(__file__).resolve().parents[1]
TWO_PI = 2 * math.pi


def angle_gap(a: float, b: float, period: float = TWO_PI) -> float:
    return abs(math.remainder(a - b, period))


# ----------------------------------------------------------------------------------------------
# Squeeze functions and Goldberg plans
# ----------------------------------------------------------------------------------------------


def test_hull_squeeze_function_of_a_rectangle_is_goldbergs():
    # a jaw squeeze of a 2 x 1 rectangle stops with either side flat: stable at 0 and pi/2
    sf = squeeze_function(SHAPES["rectangle"], "hull")
    assert sf.period == pytest.approx(math.pi)
    assert np.allclose(sorted(np.mod(sf.stable, math.pi)), [0.0, math.pi / 2], atol=1e-9)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_squeeze_periods_follow_the_symmetry_of_what_is_squeezed(name):
    # docs/notes.md: a squeeze function has period 2 pi / (r (1 + r mod 2)) for rotational symmetry of order r;
    # the squeeze field acts on the area (the part's own r), a jaw on the convex hull (the hull's r)
    part = SHAPES[name]
    for model, r in (("field", rotational_symmetry(part)), ("hull", hull_symmetry(part))):
        assert squeeze_function(part, model).period == pytest.approx(TWO_PI / (r * (1 + r % 2)), rel=1e-12)


@pytest.mark.parametrize("name", ["T", "dovetail", "slot_block", "L"])
def test_goldberg_plan_brings_every_orientation_to_the_target(name):
    sf = squeeze_function(SHAPES[name])
    plan = plan_squeezes(sf, 0.4)
    assert plan.feasible
    assert plan.widths[-1] == pytest.approx(sf.period)
    for theta0 in np.linspace(0.0, TWO_PI, 97):
        assert angle_gap(plan.apply(sf, theta0), 0.4, sf.period) < 1e-9


@pytest.mark.slow
def test_two_squeeze_plan_holds_in_simulation():
    part = SHAPES["T"]
    sf = squeeze_function(part)
    plan = plan_squeezes(sf, 0.4)
    assert len(plan.angles) == 2
    for theta0 in (0.3, 2.0):
        pose, vel = part.pose_from_centroid((0.0, 0.0), theta0), (0.0, 0.0, 0.0)
        for phi in plan.angles:
            traj = simulate(part, squeeze(phi), pose, damping=1.0, duration=30.0, velocity=vel, settings=FAST)
            pose, vel = traj.final_pose, traj.states[-1, 3:]
        assert angle_gap(pose.theta, plan.apply(sf, theta0)) < 1e-3


# ----------------------------------------------------------------------------------------------
# The comparison of the strategies
# ----------------------------------------------------------------------------------------------


def quasi_static_ends(part, strategy, target: float):
    """A function: where a start ends, quasi-statically, found without the comparison's bookkeeping.

    Squeeze: Goldberg's plan for the target, its squeezes applied one after the other through the
    squeeze function. A single static field: the stable equilibrium (:func:`equilibria` of the field
    as applied, already turned) whose basin, between the two unstable orientations around it, holds
    the start.
    """
    if strategy.strategy == "squeeze":
        sf = squeeze_function(part)
        plan = plan_squeezes(sf, target)
        assert len(plan.angles) == len(strategy.fields) == strategy.steps
        return lambda theta0: plan.apply(sf, theta0)
    eqs = equilibria(part, strategy.fields[0])
    stable = [e.theta for e in eqs if e.stability == "stable"]
    unstable = sorted(e.theta % TWO_PI for e in eqs if e.stability == "unstable")
    if not unstable:
        return lambda theta0: stable[0]
    bounds = unstable + [unstable[0] + TWO_PI]

    def end(theta0: float) -> float:
        lifted = theta0 % TWO_PI
        if lifted < unstable[0]:
            lifted += TWO_PI
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            if lo < lifted < hi:
                inside = [s + shift for s in stable for shift in (-TWO_PI, 0.0, TWO_PI) if lo < s + shift < hi]
                assert len(inside) == 1
                return inside[0]
        raise AssertionError(f"start {theta0} lies on a basin boundary")

    return end


FAST_COVERAGE = {"rectangle", "square"}
"""Shapes whose coverage sweep runs in make check; every shape's runs in make test."""


@pytest.mark.parametrize("name", [n if n in FAST_COVERAGE else pytest.param(n, marks=pytest.mark.slow)
                                  for n in sorted(SHAPES)])
def test_strategy_coverage_is_the_share_of_a_brute_force_sweep_of_starts(name):
    """The starts a strategy brings to the target, counted on a fine grid of initial orientations.

    Each of 720 starts (offset from the grid's round values so none sits on a basin boundary) is sent
    through the strategy quasi-statically (:func:`quasi_static_end`) and counted when it ends at the
    target modulo the part's own symmetry. The reported coverage must be that share, to the grid's
    resolution (each boundary of a reported interval can misplace one start), and every start must be
    in the reported intervals exactly when it ends at the target (away from the boundaries).
    """
    part = SHAPES[name]
    target = 0.5
    comp = orientation_strategies(part, target, timing_samples=0)
    assert [s.strategy for s in comp.strategies] == ["curl", "squeeze", "elliptic", "radial_gravity"]
    period = TWO_PI / rotational_symmetry(part)
    n = 720
    starts = (np.arange(n) + 0.5 + 1e-3 * math.pi) * TWO_PI / n
    for s in comp.strategies:
        if s.strategy == "curl":
            # eq. 15: the sensed turn is planned for every start; the part must be centred on the curl
            assert s.reaches_target and s.coverage == 1.0 and s.needs_sensing and s.outcomes == 1
            continue
        assert not s.needs_sensing
        if s.strategy == "squeeze":
            # docs/notes.md: squeezes orient modulo the period 2 pi / (r (1 + r mod 2)), which is the symmetry
            # period 2 pi / r itself for even r and half of it for odd r: coverage 1 or 1/2 (hand derivation)
            r = rotational_symmetry(part)
            assert s.coverage == pytest.approx(1.0 if r % 2 == 0 else 0.5, abs=1e-9)
        if not s.fields or not s.reaches_target:
            assert s.coverage == 0.0 and s.from_orientations == ()
            continue
        end = quasi_static_ends(part, s, target)
        ends = np.array([angle_gap(end(t), target, period) < 1e-6 for t in starts])
        edges = [e for interval in s.from_orientations for e in interval if 0.0 < e < TWO_PI]
        slack = 2 * len(s.from_orientations) + 2
        assert abs(s.coverage - ends.mean()) <= slack / n, (s.strategy, s.coverage, ends.mean())
        listed = np.array([any(lo <= t <= hi for lo, hi in s.from_orientations) for t in starts])
        near_edge = np.array([any(abs(t - e) < 1.5 * TWO_PI / n for e in edges) for t in starts], dtype=bool)
        assert np.array_equal(listed[~near_edge], ends[~near_edge]), s.strategy


def test_elliptic_field_cannot_orient_a_part_with_isotropic_second_moments():
    # docs/notes.md: the elliptic torque is (alpha - beta) Jxy, zero at every angle when J is isotropic
    for name in ("square", "triangle"):
        part = SHAPES[name]
        assert np.allclose(np.linalg.eigvalsh(part.second_moments), part.second_moments[0, 0], rtol=1e-9)
        ell = orientation_strategies(part, 0.5, timing_samples=0).strategy("elliptic")
        assert not ell.reaches_target and ell.coverage == 0.0 and ell.outcomes == 0


def sampled_start(strategy, margin: float = 0.05) -> float:
    """The one start the comparison simulates with ``timing_samples=1``: the middle of the circle, pi,
    if it lies ``margin`` inside a reaching interval, else the middle of the first interval (the
    squeeze samples the whole circle)."""
    intervals = ((0.0, TWO_PI),) if strategy.strategy == "squeeze" else strategy.from_orientations
    if any(lo + margin <= math.pi <= hi - margin for lo, hi in intervals):
        return math.pi
    lo, hi = next((lo, hi) for lo, hi in intervals if hi - lo > 2 * margin)
    return 0.5 * (lo + hi)


@pytest.mark.slow
def test_strategy_durations_are_the_settle_times_of_re_simulated_starts():
    """Each strategy's duration against an independent simulation of its sampled start.

    The curl's is exact: the worst start turns by pi (the L has no symmetry), eq. 15 gives the total
    turn beta (pi - 2) / (2 k) = pi, and the settle time is when the simulated angle comes within the
    tolerance of it for good. The others settle on a simulated final angle that their run takes once
    the motion left is below a tenth of the tolerance: so in a re-run of the sampled start (from the
    field's equilibrium position at that angle, to a far horizon) the angle at the reported duration is
    the tolerance from the end to within that tenth, and stays within 1.1 tolerances afterwards.
    """
    part = SHAPES["L"]
    tolerance = 1e-3
    comp = orientation_strategies(part, 0.5, timing_samples=1, tolerance=tolerance)
    curl = comp.strategy("curl")
    beta = curl.fields[0].beta
    assert beta * (math.pi - 2) / 2.0 == pytest.approx(math.pi, rel=1e-12)  # eq. 15, k = 1
    traj = simulate(part, curl.fields[0], part.pose_from_centroid((0.0, 0.0), 0.0), 1.0, 30.0,
                    settings=IntegratorSettings(rtol=1e-12, atol=1e-13))
    exact = optimize.brentq(lambda t: float(traj.state_at(t)[2]) - (math.pi - tolerance), math.pi / 2, 30.0,
                            xtol=1e-13)
    assert curl.duration == pytest.approx(exact, abs=1e-7)
    for s in comp.strategies[1:]:
        assert s.matched == s.sampled == 1 and len(s.fields) == 1
        theta0 = sampled_start(s)
        if s.strategy == "squeeze":
            start = part.pose_from_centroid((0.0, 0.0), theta0)
        else:
            c0 = PotentialModel(part, potential_terms(s.fields[0])).translation(theta0, None)
            start = part.pose_from_centroid(c0, theta0)
        horizon = 3 * s.duration
        traj = simulate(part, s.fields[0], start, 1.0, horizon, settings=IntegratorSettings(rtol=1e-10, atol=1e-12))
        final = traj.final_pose.theta
        assert abs(float(traj.state_at(s.duration)[2]) - final) == pytest.approx(tolerance, abs=0.1 * tolerance)
        after = np.linspace(s.duration, horizon, 2001)
        assert np.abs(traj.state_at(after)[:, 2] - final).max() <= 1.1 * tolerance, s.strategy


def test_strategies_script_writes_the_table(tmp_path):
    spec = importlib.util.spec_from_file_location("strategies_table", ROOT / "scripts" / "strategies_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "strategies.md"
    assert module.main(["--samples", "0", "--shapes", "square", "triangle", "--output", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert "| square |" in text and "| triangle |" in text
    committed = (ROOT / "docs" / "strategies.md").read_text(encoding="utf-8")
    for name in SHAPES:
        assert f"| {name} |" in committed


def test_bad_inputs_name_what_was_expected():
    with pytest.raises(InvalidFieldError, match="'field' or 'hull'"):
        squeeze_function(SHAPES["square"], "jaw")
    with pytest.raises(InvalidFieldError, match="0 < alpha < beta"):
        orientation_strategies(SHAPES["square"], 0.0, elliptic=(2.0, 1.0), timing_samples=0)
    with pytest.raises(InvalidFieldError, match="0 < ratio < 1"):
        orientation_strategies(SHAPES["square"], 0.0, gravity_ratio=1.5, timing_samples=0)
