"""The least total time an actuator force bound allows: a bang-bang bound on the damped motion of each part.

Conventions: ``docs/conventions.md``; the derivation is in ``docs/strategies.md`` ("A lower bound on the total
time"). An array whose force per unit area is bounded by ``F`` (``actuators.max_force``) moves a part of density
``rho`` under viscous damping ``k`` (per unit area, eqs. 3–5) by

* translation: ``rho x'' + k x' = u`` with ``u`` the mean of ``f`` over the part, so ``|u| <= F``;
* rotation: ``rho theta'' + k theta' = T / J`` (eq. 2 with eq. 5, ``I_z = rho J``), and the torque of a field with
  ``|f| <= F`` is at most ``F W`` with ``W = integral of |r| over the part`` (the bound is reached by the field
  ``F rot90(r) / |r|``), so ``|T / J| <= F W / J``.

For ``rho x'' + k x' = u``, ``|u| <= U``, from rest to rest over a distance ``d``, the least time is that of the
bang-bang control ``+U`` for ``t1`` then ``-U`` for ``t2`` (Pontryagin: a second-order system with real poles
``0`` and ``-k/rho`` switches at most once). With ``a = k / rho`` the braking phase ends at rest when
``t2 = ln(2 - exp(-a t1)) / a``, and the distance covered is ``d = (U / k) (t1 - t2)``: :func:`bang_bang_time`
solves this for ``t1`` and returns ``t1 + t2``.

Positions are not sensed (paper, assumption 2): a plan must succeed from every start its half plane allows, so each
part's translation is the longest from a start allowed at its sensed angle to its assembled centroid. Each part's
time is at least the larger of its translation's and its rotation's (each alone is a relaxation of the two
together), the parts move in parallel, and the bound is the larger of the two parts' times
(:func:`total_time_lower_bound`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy import optimize

from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role, allowed_centroids
from fieldassembly.errors import PlanningError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import radial_integrals
from fieldassembly.geometry.pose import wrap_angle
from fieldassembly.validators import positive

__all__ = ["radial_moment", "bang_bang_time", "PartBound", "LowerBound", "total_time_lower_bound"]


def radial_moment(part: Part) -> float:
    """``W``, the integral of the distance ``|r|`` to the centroid over the part's area (exact edge integrals,
    :func:`~fieldassembly.geometry.polygons.radial_integrals`).

    Examples
    --------
    >>> from fieldassembly.geometry.shapes import make_shape
    >>> round(radial_moment(make_shape("rectangle", width=1.0, height=1.0)), 6)  # (sqrt 2 + asinh 1) / 6
    0.382598
    """
    return float(radial_integrals(part.rings_local, part.centroid).distance)


def bang_bang_time(distance: float, density: float, damping: float, bound: float) -> float:
    """The least time to move ``distance`` from rest to rest under ``rho x'' + k x' = u``, ``|u| <= bound``.

    Parameters
    ----------
    distance : float
        ``d >= 0`` (length, or radians for a turn).
    density, damping : float
        ``rho > 0`` and ``k > 0``.
    bound : float
        ``U > 0``, the largest ``|u|`` (force per unit area, or torque per unit second moment).

    Returns
    -------
    float
        ``t1 + t2`` of the bang-bang control (module docstring); 0 for ``d = 0``.

    Examples
    --------
    >>> round(bang_bang_time(0.0, 1.0, 0.3, 1.0), 12)
    0.0
    """
    d = abs(float(distance))
    rho = positive(density, "density", PlanningError)
    k = positive(damping, "damping", PlanningError)
    u = positive(bound, "bound", PlanningError)
    if d == 0.0:
        return 0.0
    a = k / rho
    target = d * k / u

    def brake(t1: float) -> float:
        return math.log(2.0 - math.exp(-a * t1)) / a

    # t1 - t2(t1) rises from 0 to infinity (its slope is 1 - e^{-a t1} / (2 - e^{-a t1}) > 0), and exceeds
    # t1 - ln(2) / a: t1 = target + ln 2 / a brackets the root
    high = target + math.log(2.0) / a
    t1 = optimize.brentq(lambda t: t - brake(t) - target, 0.0, high, xtol=1e-15 * max(high, 1.0), rtol=1e-14,
                         maxiter=500)
    return float(t1 + brake(t1))


@dataclass(frozen=True)
class PartBound:
    """One part's share of the lower bound.

    Attributes
    ----------
    distance : float
        The longest translation from a start its half plane allows to its assembled centroid.
    turn : float
        The size of the shortest turn from its sensed angle to its assembled angle (radians).
    translation_time, rotation_time : float
        :func:`bang_bang_time` of each under the force bound.
    """

    distance: float
    turn: float
    translation_time: float
    rotation_time: float

    @property
    def time(self) -> float:
        return max(self.translation_time, self.rotation_time)


@dataclass(frozen=True)
class LowerBound:
    """The least total time the force bound allows (report.json's ``plan.lower_bound`` is :attr:`time`).

    Attributes
    ----------
    max_force : float
    parts : dict
        ``{Role: PartBound}``.
    """

    max_force: float
    parts: dict

    @property
    def time(self) -> float:
        return max(b.time for b in self.parts.values())

    def to_dict(self) -> dict:
        return {"max_force": self.max_force, "time": self.time,
                "parts": {str(r): {"distance": b.distance, "turn": b.turn, "translation_time": b.translation_time,
                                   "rotation_time": b.rotation_time} for r, b in self.parts.items()}}


def total_time_lower_bound(problem: AssemblyProblem, max_force: float) -> LowerBound:
    """The bang-bang lower bound on any plan's total time under the force bound ``max_force`` (module docstring)."""
    force = positive(max_force, "actuators.max_force", PlanningError)
    k, ws = problem.damping, problem.workspace
    targets = problem.target_poses()
    parts = {}
    for role in ROLES:
        part = problem.part(role)
        theta = problem.sensed_theta(role)
        goal = part.centroid_world(targets[role])
        xmin, xmax, ymin, ymax = allowed_centroids(part, theta, ws.half_bounds(problem.side_of(role)))
        distance = max(math.hypot(cx - goal[0], cy - goal[1]) for cx in (xmin, xmax) for cy in (ymin, ymax))
        turn = abs(wrap_angle(targets[role].theta - theta))
        polar = part.inertia / part.density
        parts[Role(role)] = PartBound(
            float(distance), float(turn), bang_bang_time(distance, part.density, k, force),
            bang_bang_time(turn, part.density, k, force * radial_moment(part) / polar))
    return LowerBound(force, parts)
