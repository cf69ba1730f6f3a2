"""Orientation strategies the paper compares: curl, squeeze, elliptic, and radial plus gravity.

Frames, units and symbols are in ``docs/conventions.md``. The paper (section 1.3) argues that a
dynamic curl field beats the static potential fields that came before it: a sequence of squeeze
fields orients a part only up to symmetry and needs a plan per part, an elliptic field leaves two
stable orientations (none for a square), and a radial-plus-gravity field needs a pivot point
distinct from the centroid. This module makes that argument computable, from the exact statics of
:mod:`fieldassembly.studies.statics`: squeeze functions and Goldberg's backchaining plans, and the
comparison of the four strategies with simulated settle times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from scipy import optimize
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import hull_symmetry, pivot_point, rotational_symmetry
from fieldassembly.geometry.pose import Pose, angle_in_period, rotation_matrix
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.dynamics import IntegratorSettings, simulate
from fieldassembly.physics.fields.affine import Affine, AffineField, Curl, Push
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.nonaffine import UnitRadial, squeeze
from fieldassembly.physics.fields.profiles import FadeOut, Profile
from fieldassembly.studies.statics import PotentialModel, ReducedTorque, critical_points, equilibria, potential_terms
from fieldassembly.validators import number

__all__ = [
    "SqueezeFunction",
    "squeeze_function",
    "SqueezePlan",
    "plan_squeezes",
    "StrategyResult",
    "OrientationComparison",
    "orientation_strategies",
    "strategies_markdown",
]

TWO_PI = 2.0 * math.pi


# ----------------------------------------------------------------------------------------------
# Squeeze functions and Goldberg's plan
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SqueezeFunction:
    """Where a squeeze along a line at angle 0 sends each orientation (quasi-static).

    Attributes
    ----------
    model : str
        ``"field"`` (the squeeze *field*: area bisector and the exact turn function of Böhringer,
        Donald and MacDonald) or ``"hull"`` (a jaw squeeze, Goldberg: the diameter function of the
        convex hull).
    period : float
        The smallest T with ``s(theta + T) = s(theta) + T``; pi divided by an integer.
    unstable : tuple of float
        Basin boundaries ``u_0 < ... < u_{m-1}`` in [0, period).
    stable : tuple of float
        ``e_j`` in ``(u_j, u_{j+1})`` (lifted, with ``u_m = u_0 + period``): every orientation in that
        open interval ends at ``e_j``.
    stiffness : float
        Smallest ``d²U*/dtheta²`` over the stable orientations of a unit squeeze field (torque per
        radian); nan for the hull model, which has no dynamics.
    """

    model: str
    period: float
    unstable: tuple[float, ...]
    stable: tuple[float, ...]
    stiffness: float = math.nan

    def __call__(self, theta: float) -> float:
        """Final orientation (lifted: on the same branch as ``theta``) of a part starting at ``theta``."""
        if not self.stable:
            return float(theta)
        u0 = self.unstable[0]
        k = math.floor((theta - u0) / self.period)
        x = theta - k * self.period
        j = int(np.searchsorted(np.asarray(self.unstable), x, side="right")) - 1
        return self.stable[max(j, 0)] + k * self.period


def _period_of(stable: np.ndarray, unstable: np.ndarray, half_turn: float) -> float:
    """The smallest pi/j under which both sets of angles (mod pi) are invariant."""
    for j in range(12, 1, -1):
        shift = half_turn / j

        def invariant(points: np.ndarray) -> bool:
            moved = np.mod(points + shift, half_turn)
            gaps = np.abs(np.remainder(moved[:, None] - points[None, :] + half_turn / 2, half_turn) - half_turn / 2)
            return bool(np.all(gaps.min(axis=1) < 1e-6))

        if len(stable) % j == 0 and invariant(stable) and invariant(unstable):
            return shift
    return half_turn


def _field_squeeze_points(part: Part, samples: int) -> tuple[list[float], list[float], float]:
    model = PotentialModel(part, potential_terms(squeeze(0.0)))
    reduced = ReducedTorque(model)
    roots, runs = critical_points(reduced, 0.0, math.pi, samples, 1e-13 * model.torque_scale,
                                   1e-10 * model.torque_scale)
    if roots is None or runs:
        return [], [], math.nan
    stable = [angle_in_period(t, math.pi) for t, b, a in roots if b > 0 > a]
    unstable = [angle_in_period(t, math.pi) for t, b, a in roots if b < 0 < a]
    step = 1e-6
    slopes = [(reduced(t - step) - reduced(t + step)) / (2.0 * step) for t in stable]
    return stable, unstable, float(min(slopes)) if slopes else math.nan


def _hull_squeeze_points(part: Part, samples: int) -> tuple[list[float], list[float]]:
    hull = np.asarray(Polygon(part.vertices_local).convex_hull.exterior.coords)[:-1]

    def width(theta: float) -> float:
        y = hull @ rotation_matrix(theta)[1]
        return float(y.max() - y.min())

    # minima of the diameter function are where a hull edge lies flat on a jaw
    edges = np.roll(hull, -1, axis=0) - hull
    flats = sorted({angle_in_period(-math.atan2(e[1], e[0]), math.pi) for e in edges})
    delta = 1e-7
    stable = [t for t in flats if width(t - delta) > width(t) < width(t + delta)]
    unstable = []
    for i, a in enumerate(stable):
        b = stable[(i + 1) % len(stable)] + (math.pi if i + 1 == len(stable) else 0.0)
        res = optimize.minimize_scalar(lambda t: -width(t), bounds=(a, b), method="bounded",
                                       options={"xatol": 1e-12})
        unstable.append(angle_in_period(float(res.x), math.pi))
    del samples
    return stable, unstable, math.nan


def squeeze_function(part: Part, model: str = "field", *, samples: int = 180) -> SqueezeFunction:
    """The squeeze function of ``part`` for a squeeze along a line at angle 0.

    Parameters
    ----------
    part : Part
    model : {"field", "hull"}
        ``"field"``: the programmable squeeze field (unit force toward the line, on every point of
        the area), from the exact reduced torque; this is what :func:`fieldassembly.simulate` does.
        ``"hull"``: Goldberg's jaw squeeze, from the diameter function of the convex hull.
    samples : int
        Grid cells over [0, pi) bracketing the roots of the field model's reduced torque.

    Returns
    -------
    SqueezeFunction
        With no equilibria (empty tuples) if the part has no preferred orientation.
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    if model not in ("field", "hull"):
        raise InvalidFieldError(f"squeeze_function: model must be 'field' or 'hull', got {model!r}")
    points = _field_squeeze_points if model == "field" else _hull_squeeze_points
    stable, unstable, stiffness = points(part, samples)
    if not stable or len(stable) != len(unstable):
        return SqueezeFunction(model, math.pi, (), ())
    stable_a, unstable_a = np.sort(stable), np.sort(unstable)
    period = _period_of(stable_a, unstable_a, math.pi)
    u = np.sort(np.mod(unstable_a, period))
    u = u[np.concatenate([[True], np.diff(u) > 1e-7])]
    if len(u) > 1 and u[-1] - u[0] > period - 1e-7:
        u = u[:-1]
    e_mod = np.sort(np.mod(stable_a, period))
    e_mod = e_mod[np.concatenate([[True], np.diff(e_mod) > 1e-7])]
    lifted = []
    for j in range(len(u)):
        hi = u[j + 1] if j + 1 < len(u) else u[0] + period
        inside = [e + k * period for e in e_mod for k in (0, 1) if u[j] < e + k * period < hi]
        if len(inside) != 1:
            return SqueezeFunction(model, math.pi, (), ())
        lifted.append(inside[0])
    return SqueezeFunction(model, float(period), tuple(float(v) for v in u), tuple(float(v) for v in lifted),
                           stiffness)


@dataclass(frozen=True)
class SqueezePlan:
    """An open-loop sequence of squeezes (Goldberg's backchaining on a squeeze function).

    Attributes
    ----------
    angles : tuple of float
        Squeeze-line angles, in the order they are applied.
    final_orientation : float
        The orientation every start ends at, modulo ``period`` (the target, when feasible).
    period : float
        The squeeze function's period: the plan fixes the orientation only modulo this.
    widths : tuple of float
        Goldberg's interval widths, from the last squeeze back to the first (the last is ``period``).
    margin : float
        Smallest slack (radians) between an image interval and the basin it must land in: the
        angular error each squeeze tolerates (inf for a single squeeze, which takes any start).
    feasible : bool
    reason : str
        Why the plan is infeasible ("" when feasible).
    """

    angles: tuple[float, ...]
    final_orientation: float
    period: float
    widths: tuple[float, ...]
    margin: float
    feasible: bool
    reason: str = ""

    def apply(self, function: SqueezeFunction, theta: float) -> float:
        """The orientation (lifted) that the plan produces from a start at ``theta``."""
        for phi in self.angles:
            theta = phi + function(theta - phi)
        return theta


def plan_squeezes(function: SqueezeFunction, target_theta: float) -> SqueezePlan:
    """Goldberg's backchaining plan that brings every orientation to ``target_theta`` mod the period.

    Parameters
    ----------
    function : SqueezeFunction
    target_theta : float
        Desired final orientation of the part's frame, radians.

    Returns
    -------
    SqueezePlan
        Infeasible (with a reason) when the part has no stable squeeze orientation or the greedy
        widths stop growing.

    Notes
    -----
    Goldberg (1993): the widest basin ``w_1`` maps to one point. Given ``w_i``, the widest open
    interval whose image is narrower than ``w_i`` spans whole basins ``p..q`` with
    ``e_q - e_p < w_i``; its width ``u_{q+1} - u_p`` is ``w_{i+1}``. Once ``w = period`` every
    orientation is covered. Each squeeze is turned so that its image is centered in the next
    interval, which leaves the largest angular margin.
    """
    target = number(target_theta, "target_theta")
    period = function.period
    if not function.stable:
        return SqueezePlan((), target, period, (), 0.0, False,
                           "no stable squeeze orientation: the turn function has no root with negative slope")
    m = len(function.stable)
    u = np.array([function.unstable[j % m] + (j // m) * period for j in range(3 * m + 1)])
    e = np.array([function.stable[j % m] + (j // m) * period for j in range(3 * m)])
    widths_basin = u[1:m + 1] - u[:m]
    j1 = int(np.argmax(widths_basin))
    levels = [(j1, j1)]
    widths = [float(widths_basin[j1])]
    while widths[-1] < period - 1e-12:
        best = None
        for p in range(m):
            for q in range(p, p + m):
                image = e[q] - e[p]
                if image < widths[-1] - 1e-12:
                    width = u[q + 1] - u[p]
                    key = (width, -image)
                    if best is None or key > best[0]:
                        best = (key, p, q)
        if best is None or best[0][0] <= widths[-1] + 1e-12:
            return SqueezePlan((), target, period, tuple(widths), 0.0, False,
                               "Goldberg's interval widths stopped growing before covering the period")
        widths.append(float(best[0][0]))
        levels.append((best[1], best[2]))
    # backchain: the last squeeze puts the widest basin's equilibrium on the target
    angles = [target - e[j1]]
    goal = (angles[0] + u[j1], angles[0] + u[j1 + 1])
    margin = math.inf
    for p, q in levels[1:]:
        phi = 0.5 * (goal[0] + goal[1]) - 0.5 * (e[p] + e[q])
        margin = min(margin, 0.5 * ((goal[1] - goal[0]) - (e[q] - e[p])))
        angles.append(phi)
        goal = (phi + u[p], phi + u[q + 1])
    angles.reverse()
    return SqueezePlan(tuple(float(a) for a in angles), target, period, tuple(widths),
                       float(margin), True)


# ----------------------------------------------------------------------------------------------
# Orientation strategies compared
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StrategyResult:
    """How one strategy does at bringing a part to a target orientation.

    Attributes
    ----------
    strategy : str
        ``"curl"``, ``"squeeze"``, ``"elliptic"`` or ``"radial_gravity"``.
    reaches_target : bool
        Whether the target (modulo the part's own symmetry) is reached from a set of initial
        orientations of positive measure.
    from_orientations : tuple of (float, float)
        Intervals of initial orientations in [0, 2 pi) that end at the target (quasi-statically).
    coverage : float
        Their total measure divided by 2 pi.
    outcomes : int
        Number of distinct final orientations (modulo the part's symmetry) over all starts; 1 means
        the strategy orients the part uniquely, 0 that it does not orient it at all.
    steps : int
        Fields applied in sequence.
    duration : float or None
        Simulated time for the slowest sampled start to come within ``tolerance`` of its final
        orientation, summed over the steps (the curl's is exact, from eq. 15's response). None when
        not measured, inf when a start did not settle.
    needs_sensing : bool
        Whether the initial orientation must be measured (only the curl needs it).
    fields : tuple of Field
        The fields to apply in order (for the curl, the one for the worst-case start).
    matched : int or None
        Sampled starts whose simulated final orientation agreed with the quasi-static prediction.
    sampled : int
        Sampled starts simulated.
    note : str
        What limits the strategy.
    """

    strategy: str
    reaches_target: bool
    from_orientations: tuple[tuple[float, float], ...]
    coverage: float
    outcomes: int
    steps: int
    duration: float | None
    needs_sensing: bool
    fields: tuple[Field, ...]
    matched: int | None
    sampled: int
    note: str


@dataclass(frozen=True, eq=False)
class OrientationComparison:
    """The four strategies side by side for one part and target.

    Attributes
    ----------
    part : Part
    target_theta : float
    symmetry : int
        Order of the part's rotational symmetry (:func:`rotational_symmetry`).
    hull_symmetry : int
        Order of its convex hull's rotational symmetry.
    squeeze_period : float
        Period of the part's squeeze function (field model).
    strategies : tuple of StrategyResult
        In the order curl, squeeze, elliptic, radial_gravity.
    """

    part: Part
    target_theta: float
    symmetry: int
    hull_symmetry: int
    squeeze_period: float
    strategies: tuple[StrategyResult, ...]

    def strategy(self, name: str) -> StrategyResult:
        for s in self.strategies:
            if s.strategy == name:
                return s
        raise InvalidFieldError(
            f"strategy: expected one of {[s.strategy for s in self.strategies]}, got {name!r}"
        )


def _congruent(a: float, b: float, period: float, tol: float = 1e-6) -> bool:
    return abs(math.remainder(a - b, period)) <= tol


def _merge(intervals: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """Merge intervals on [0, 2 pi) (each given with lo < hi, possibly beyond 2 pi)."""
    pieces: list[tuple[float, float]] = []
    for lo, hi in intervals:
        lo_w = angle_in_period(lo)
        hi_w = lo_w + (hi - lo)
        if hi_w > TWO_PI + 1e-12:
            pieces.extend([(lo_w, TWO_PI), (0.0, hi_w - TWO_PI)])
        else:
            pieces.append((lo_w, min(hi_w, TWO_PI)))
    pieces.sort()
    out: list[list[float]] = []
    for lo, hi in pieces:
        if out and lo <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return tuple((float(a), float(b)) for a, b in out)


def _measure(intervals: Sequence[tuple[float, float]]) -> float:
    return float(sum(b - a for a, b in intervals)) / TWO_PI


def _distinct(angles: Sequence[float], period: float) -> int:
    reps: list[float] = []
    for a in angles:
        if not any(_congruent(a, r, period) for r in reps):
            reps.append(a)
    return len(reps)


@dataclass(frozen=True)
class _Timing:
    duration: float | None
    matched: int | None
    sampled: int


def _measured_settle(part: Part, fld: Field, state_pose: Pose, velocity, damping: float, tolerance: float,
            stiffness: float, settings: IntegratorSettings) -> tuple[float, Pose, np.ndarray]:
    """Run until the orientation stays within ``tolerance`` of where it ends; return that time.

    The run is extended (up to five spans) until the motion left, estimated as the speed over the
    slowest linearized decay rate, is below a tenth of the tolerance. The settle time is located on
    the integrator's dense output. Returns ``inf`` if the part does not settle.
    """
    rate = _rotation_mode_rate(part, damping, stiffness)
    horizon = float(min(max(2.0 * math.log(10.0 / tolerance) / rate, 5.0), 2000.0))
    trajectories = []
    pose, vel, t0 = state_pose, velocity, 0.0
    for _ in range(5):
        traj = simulate(part, fld, pose, damping, horizon, velocity=vel, t_start=t0, settings=settings)
        trajectories.append(traj)
        pose, vel, t0 = traj.final_pose, traj.states[-1, 3:], float(traj.times[-1])
        drift = (abs(vel[2]) + float(np.hypot(vel[0], vel[1])) / max(part.radius, 1e-12)) / rate
        if drift <= 0.1 * tolerance:
            break
    else:
        return math.inf, pose, vel
    final = pose.theta
    for traj in reversed(trajectories):
        err = np.abs(traj.states[:, 2] - final) - tolerance
        outside = np.flatnonzero(err > 0.0)
        if outside.size == 0:
            continue
        i = int(outside[-1])
        if i + 1 >= len(traj.times):
            return float(traj.times[-1]), pose, vel

        def excess(t: float) -> float:
            return abs(float(traj.state_at(t)[2]) - final) - tolerance

        return float(optimize.brentq(excess, traj.times[i], traj.times[i + 1], xtol=1e-9)), pose, vel
    return 0.0, pose, vel


def _rotation_mode_rate(part: Part, damping: float, stiffness: float) -> float:
    """Slowest decay rate of the linearized rotation ``I θ'' + (k/rho) I θ' + kappa θ = 0``.

    Per-area damping is proportional to the mass matrix (docs/notes.md), so every mode decays like a
    damped oscillator with ``a = k/rho`` and ``w0² = kappa / I`` (:func:`closed_form.slowest_decay_rate`);
    an unknown stiffness is taken as critical. Floored at 1e-6 so a neutral mode still has a horizon.
    """
    a = damping / part.density
    wn2 = max(stiffness, 1e-12) / part.inertia if math.isfinite(stiffness) else 0.25 * a * a
    return max(cf.slowest_decay_rate(a, wn2), 1e-6)


def _sample_starts(intervals: Sequence[tuple[float, float]], count: int, margin: float) -> list[float]:
    """Up to ``count`` starts spread over the intervals, at least ``margin`` inside them."""
    if count <= 0:
        return []
    grid = (np.arange(count) + 0.5) * TWO_PI / count
    out = [float(t) for t in grid
           if any(lo + margin <= t <= hi - margin for lo, hi in intervals)]
    if not out:
        for lo, hi in intervals:
            if hi - lo > 2 * margin:
                out.append(0.5 * (lo + hi))
                break
    return out[:count]


def _curl_result(part: Part, target: float, damping: float, tolerance: float, profile: Profile,
                 symmetry_period: float) -> StrategyResult:
    worst = 0.5 * symmetry_period
    beta = cf.curl_beta_for_angle(worst, damping, profile)
    fld = Curl(beta, profile=profile)
    # exact settle time: the remaining turn after the field is off decays as exp(-(k/rho) t)
    settle = cf.first_order_settle_time(beta, part.density, damping, profile, tolerance, not_before_end=False)
    return StrategyResult(
        "curl", True, ((0.0, TWO_PI),), 1.0, 1, 1, float(settle), True, (fld,), None, 0,
        "eq. 15: beta = k theta / G from the sensed initial orientation; the part must be centered "
        f"on the curl; worst case is a turn of {worst:.4g} rad (half the part's symmetry period)",
    )


def _squeeze_result(part: Part, target: float, damping: float, tolerance: float, symmetry_period: float,
                    samples: int, margin: float, settings: IntegratorSettings) -> tuple[StrategyResult, float]:
    sf = squeeze_function(part, "field")
    plan = plan_squeezes(sf, target)
    if not plan.feasible:
        return StrategyResult("squeeze", False, (), 0.0, 0, 0, None, False, (), None, 0, plan.reason), sf.period
    fields = tuple(squeeze(phi) for phi in plan.angles)
    # the first squeeze's basins partition the circle; push each basin's midpoint through the plan
    phi1 = plan.angles[0]
    m = len(sf.stable)
    reached: list[tuple[float, float]] = []
    finals = []
    bounds = list(sf.unstable) + [sf.unstable[0] + sf.period]
    first = math.floor((0.0 - phi1 - bounds[-1]) / sf.period)
    last = math.ceil((TWO_PI - phi1 - bounds[0]) / sf.period)
    for k in range(first, last + 1):
        for j in range(m):
            lo = phi1 + bounds[j] + k * sf.period
            hi = phi1 + bounds[j + 1] + k * sf.period
            if hi <= 0.0 or lo >= TWO_PI:
                continue
            final = plan.apply(sf, 0.5 * (lo + hi))
            finals.append(final)
            if _congruent(final, target, symmetry_period):
                reached.append((max(lo, 0.0), min(hi, TWO_PI)))
    intervals = _merge(reached)
    outcomes = _distinct(finals, symmetry_period)
    timing = _Timing(None, None, 0)
    if samples > 0:
        starts = _sample_starts(((0.0, TWO_PI),), samples, margin)
        worst, matched = 0.0, 0
        for theta0 in starts:
            pose = part.pose_from_centroid((0.0, 0.0), theta0)
            vel = np.zeros(3)
            elapsed = 0.0
            for phi, fld in zip(plan.angles, fields):
                settle, pose, vel = _measured_settle(part, fld, pose, vel, damping, tolerance, sf.stiffness, settings)
                elapsed += settle
            worst = max(worst, elapsed)
            matched += int(_congruent(pose.theta, plan.apply(sf, theta0), TWO_PI, 10 * tolerance))
        timing = _Timing(worst, matched, len(starts))
    margin = ("a single squeeze takes any start" if len(plan.angles) == 1
              else f"each squeeze tolerates {plan.margin:.3g} rad of error")
    note = (f"{len(plan.angles)} squeeze(s), Goldberg backchaining on the field's squeeze function; "
            f"oriented modulo the squeeze period {sf.period:.4g} rad; {margin}; sensorless")
    return StrategyResult("squeeze", bool(intervals), intervals, _measure(intervals), outcomes, len(plan.angles),
                          timing.duration, False, fields, timing.matched, timing.sampled, note), sf.period


def _single_field_result(name: str, part: Part, fld: Field, target: float, damping: float, tolerance: float,
                         symmetry_period: float, samples: int, margin: float, settings: IntegratorSettings,
                         note_if_none: str) -> StrategyResult:
    """A strategy that is one static field whose stable orientations are rotated onto the target."""
    eqs = equilibria(part, fld)
    stable = [e for e in eqs if e.stability == "stable"]
    if not stable:
        neutral = any(e.stability == "neutral" for e in eqs)
        return StrategyResult(name, False, (), 0.0, 0, 1, None, False, (fld,), None, 0,
                              note_if_none if neutral else "no stable equilibrium")
    unstable = sorted(e.pose.theta for e in eqs if e.stability == "unstable")
    # basins between consecutive unstable orientations; pick the widest
    if unstable:
        bounds = unstable + [unstable[0] + TWO_PI]
        basins = []
        for s in stable:
            th = s.pose.theta
            for j in range(len(unstable)):
                lo, hi = bounds[j], bounds[j + 1]
                for shift in (0.0, TWO_PI):
                    if lo < th + shift < hi:
                        basins.append((hi - lo, th + shift, lo, hi))
        width, chosen, lo, hi = max(basins)
    else:
        chosen, lo, hi = stable[0].pose.theta, stable[0].pose.theta - math.pi, stable[0].pose.theta + math.pi
    turn = target - chosen
    rotated = _rotate_field(fld, turn)
    reached = []
    if unstable:
        bounds = unstable + [unstable[0] + TWO_PI]
        for j in range(len(unstable)):
            a, b = bounds[j], bounds[j + 1]
            inside = [s.pose.theta + sh for s in stable for sh in (0.0, TWO_PI) if a < s.pose.theta + sh < b]
            if inside and _congruent(inside[0], chosen, symmetry_period):
                reached.append((a + turn, b + turn))
    else:
        reached.append((lo + turn, hi + turn))
    intervals = _merge(reached)
    outcomes = _distinct([s.pose.theta for s in stable], symmetry_period)
    timing = _Timing(None, None, 0)
    if samples > 0:
        starts = _sample_starts(intervals, samples, margin)
        worst, matched = 0.0, 0
        stiff = min(s.stiffness for s in stable)
        for theta0 in starts:
            c0 = _equilibrium_centroid(part, rotated, theta0)
            pose = part.pose_from_centroid(c0, theta0)
            settle, end, _ = _measured_settle(part, rotated, pose, np.zeros(3), damping, tolerance, stiff, settings)
            worst = max(worst, settle)
            matched += int(_congruent(end.theta, target, symmetry_period, 10 * tolerance))
        timing = _Timing(worst, matched, len(starts))
    note = {
        "elliptic": "principal axes align with the field axes; the field is turned so that the long axis "
                    "lands on the target; the other stable orientation is pi away",
        "radial_gravity": "constant-magnitude radial field plus gravity (Kavraki and Lamiraux); the part "
                          "hangs with its centroid below its pivot; gravity is turned so that this lands on "
                          "the target; pivot-centroid distance "
                          f"{float(np.linalg.norm(pivot_point(part) - part.centroid)):.3g}",
    }[name]
    if outcomes > 1:
        note += f"; {outcomes} distinct stable orientations"
    return StrategyResult(name, bool(intervals), intervals, _measure(intervals), outcomes, 1, timing.duration,
                          False, (rotated,), timing.matched, timing.sampled, note)


def _equilibrium_centroid(part: Part, fld: Field, theta: float) -> np.ndarray:
    model = PotentialModel(part, potential_terms(fld))
    c = model.translation(theta, None)
    return np.zeros(2) if c is None else c


def _rotate_field(fld: Field, angle: float) -> Field:
    """The field turned by ``angle`` about the world origin (for the fields built here)."""
    rot = rotation_matrix(angle)
    if isinstance(fld, FieldSum):
        return FieldSum(tuple(_rotate_field(f, angle) for f in fld.fields))
    if isinstance(fld, UnitRadial):
        return replace(fld, center=tuple(rot @ np.asarray(fld.center)))
    if isinstance(fld, Push) and fld.region is None:
        return replace(fld, angle=fld.angle + angle)
    if isinstance(fld, AffineField) and fld.region is None:
        a, b = fld.affine()
        return Affine(rot @ a @ rot.T, rot @ b, profile=fld.profile)
    raise InvalidFieldError(f"cannot turn a {type(fld).__name__} field")


def orientation_strategies(part: Part, target_theta: float, *, damping: float = 1.0, tolerance: float = 1e-3,
                           curl_profile: Profile | None = None, elliptic: tuple[float, float] = (1.0, 2.0),
                           radial_beta: float = 1.0, gravity_ratio: float = 0.2, timing_samples: int = 3,
                           margin: float = 0.05,
                           settings: IntegratorSettings | None = None) -> OrientationComparison:
    """Compare the four ways the paper discusses of bringing ``part`` to ``target_theta``.

    Parameters
    ----------
    part : Part
    target_theta : float
        Desired orientation of the part's frame, radians.
    damping : float
        Viscous damping per unit area k (> 0) for the simulations and the curl law.
    tolerance : float
        Angular tolerance (radians, > 0) defining "settled" for the durations.
    curl_profile : Profile, optional
        Time profile of the curl (default: the paper's FadeOut).
    elliptic : (alpha, beta)
        Stiffnesses of the elliptic field along its weak and strong axes, 0 < alpha < beta.
    radial_beta, gravity_ratio : float
        Magnitude of the constant-magnitude radial field, and gravity as a fraction of it (< 1).
        The paper's point stands: nothing tells how to choose the ratio; above a part-dependent
        value a second stable orientation appears.
    timing_samples : int
        Starts to simulate per potential-field strategy (0: skip the simulations; durations None).
    margin : float
        Sampled starts keep at least this angle (radians) from basin boundaries, near which the
        time to settle grows without bound.
    settings : IntegratorSettings, optional
        Integrator settings for the timing runs (default rtol 1e-8, atol 1e-10).

    Returns
    -------
    OrientationComparison

    Raises
    ------
    InvalidGeometryError, InvalidFieldError
        For a non-Part, or parameters outside their ranges.

    Notes
    -----
    Basins and outcomes are quasi-static (the part follows its reduced potential downhill), as in
    Böhringer, Donald and MacDonald; the timing runs check them against the full dynamics and
    report how many sampled starts agreed (``matched``).
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    target = number(target_theta, "target_theta")
    damping = number(damping, "damping")
    if damping <= 0:
        raise InvalidFieldError(f"damping: expected > 0, got {damping!r}")
    tolerance = number(tolerance, "tolerance")
    if tolerance <= 0:
        raise InvalidFieldError(f"tolerance: expected > 0, got {tolerance!r}")
    alpha, beta = (number(v, f"elliptic[{i}]") for i, v in enumerate(elliptic))
    if not 0 < alpha < beta:
        raise InvalidFieldError(f"elliptic: expected 0 < alpha < beta, got ({alpha!r}, {beta!r})")
    radial_beta = number(radial_beta, "radial_beta")
    if radial_beta <= 0:
        raise InvalidFieldError(f"radial_beta: expected > 0, got {radial_beta!r}")
    ratio = number(gravity_ratio, "gravity_ratio")
    if not 0 < ratio < 1:
        raise InvalidFieldError(f"gravity_ratio: expected 0 < ratio < 1, got {gravity_ratio!r}")
    if not isinstance(timing_samples, int) or timing_samples < 0:
        raise InvalidFieldError(f"timing_samples: expected an integer >= 0, got {timing_samples!r}")
    profile = FadeOut() if curl_profile is None else curl_profile
    if not isinstance(profile, Profile):
        raise InvalidFieldError(f"curl_profile: expected a Profile, got {profile!r}")
    settings = settings or IntegratorSettings(rtol=1e-8, atol=1e-10)
    order = rotational_symmetry(part)
    period = TWO_PI / order
    curl = _curl_result(part, target, damping, tolerance, profile, period)
    squeeze_res, squeeze_period = _squeeze_result(part, target, damping, tolerance, period, timing_samples,
                                                  margin, settings)
    ell = _single_field_result(
        "elliptic", part, Affine(np.diag([-alpha, -beta])), target, damping, tolerance, period,
        timing_samples, margin, settings,
        "isotropic second moments: the elliptic torque (alpha - beta) Jxy vanishes at every orientation",
    )
    rg = _single_field_result(
        "radial_gravity", part, UnitRadial(radial_beta) + Push(ratio * radial_beta, -math.pi / 2.0), target,
        damping, tolerance, period, timing_samples, margin, settings,
        "no orientation is preferred (a neutral continuum)",
    )
    return OrientationComparison(part, target, order, hull_symmetry(part), squeeze_period,
                                 (curl, squeeze_res, ell, rg))


def _strategy_cell(s: StrategyResult) -> str:
    if not s.reaches_target:
        return f"✗ · 0% · {s.outcomes} · {s.steps} · –"
    if s.duration is None:
        time = "–"
    elif math.isinf(s.duration):
        time = "∞"
    else:
        time = f"{s.duration:.1f}"
    dagger = "†" if s.matched is not None and s.matched < s.sampled else ""
    return f"✓ · {100 * s.coverage:.0f}% · {s.outcomes} · {s.steps} · {time}{dagger}"


def strategies_markdown(comparisons: dict[str, OrientationComparison]) -> str:
    """A markdown table of comparisons (one row per named part), followed by the notes.

    Each cell reads ``reach · coverage · outcomes · steps · time``: ✓/✗ for reaching the target,
    the share of initial orientations that end there, the number of distinct final orientations,
    the number of fields in sequence, and the simulated settle time ("–" not measured, "∞" did not
    settle, † a sampled start disagreed with the quasi-static prediction).
    """
    lines = ["| shape | r | hull r | T (rad) | curl | squeeze | elliptic | radial+gravity |",
             "|---|---|---|---|---|---|---|---|"]
    notes = []
    for name, comp in comparisons.items():
        cells = " | ".join(_strategy_cell(s) for s in comp.strategies)
        lines.append(f"| {name} | {comp.symmetry} | {comp.hull_symmetry} | {comp.squeeze_period:.4f} | {cells} |")
        for s in comp.strategies:
            extra = f" (matched {s.matched}/{s.sampled})" if s.matched is not None else ""
            notes.append(f"- **{name} / {s.strategy}**: {s.note}{extra}.")
    return "\n".join(lines + ["", "## Notes per shape and strategy", ""] + notes + [""])
