"""Seating P1 against P2: a push that stops short of the seat and a docking field that presses P1 home.

Conventions: ``docs/conventions.md``. Where the assembly pose is a contact configuration (a *seat*:
:func:`is_seat`) and the problem has a contact model, the final push cannot be planned to end exactly
on the seat: with a push gain off by ``epsilon`` it ends ``epsilon d`` away, short of the seat or
(without contact) through P2. Planned past the seat instead, P1 hits P2 with the speed of its
remaining coast, ``a × (excess)``, shoves P2 and, where the push does not pass through P2's
centroid, turns it; measured on the asymmetric pair with a 10 % excess, P2 moves by 0.14 and turns by
0.036 rad, and P1 comes off the seat by 4e-3 (four tolerances) as the two decay apart.

So the seating push is split in two (:func:`design_seating`):

1. **Push** (eq. 17) for ``d_p = d / (1 + 2 b)``, ``b`` the planner's gain-error budget
   (``seating_budget``): a push gain up to ``1 + b`` stops P1 at least ``b d_p`` short of the seat.
2. **Dock**: from ``t_dock``, when the coast left at the gain ``1 + b`` is below half that standoff, a
   static radial field (eq. 6) ``-beta_d (p - c*)`` acts inside P1's *corridor*, the area P1 sweeps from
   the start of the push to the assembly pose (convex pieces, kept a clearance away from P2). Its centre
   ``c*`` is the centroid of the piece of P1 inside the corridor when P1 is ``delta`` past the seat along
   the push direction ``n`` (:func:`_dock_centre`), so that the dock's resultant and torque on P1 vanish
   exactly there: that is the pair's rest. A part wholly inside the corridor feels an ordinary radial field: no torque about its centroid (eq. 10), a centroid
   that obeys ``rho x'' + k x' + beta_d (x - c*) = 0`` (eq. 8), and an equilibrium that does not depend
   on the gain. ``beta_d = k² / (4 rho (1 + b))`` makes it critically damped at the gain ``1 + b``, so no
   gain within the budget overshoots: P1 creeps onto the seat at a speed of about ``lambda delta``
   (``lambda`` its slow rate), the contact stops it, and the field keeps pressing it home with
   ``beta_d A delta``. The dock also pulls a laterally offset P1 back onto its line (the vertical push's
   gain error), which a push cannot do.

P2 needs no field: the press moves the pair together until P1 is ``delta`` past its assembly pose, so P2 is
displaced by ``delta``, half the position tolerance, and its relative pose to P1 is the seat's. (With ``c*``
placed ``delta`` past P1's own centroid instead, the piece's centroid, which lags P1's by half the band of P1
beyond the corridor's end, reached it only 1e-4 to 4e-4 farther on: P2 came to rest up to 1.3 tolerances
from its target.) Measured at rest (the execution follows a seated pair until it has settled,
:mod:`fieldassembly.physics.contact.seated`): P1 4.96e-4 to 5.00e-4 past its assembly pose and P2 4.96e-4
to 4.99e-4 past its target on dovetail, peg_in_hole, rectangle_pair and t_slot, for ``delta`` = 5e-4.

The stage lasts ``t_dock`` plus the time the slowest case (push and dock gains ``1 - b``) takes to
close its gap to ``delta``, plus one slow time constant for the contact transient to die out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.affinity
from scipy import optimize

from fieldassembly.errors import PlanningError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import clean, convex_decomposition, swept_translation
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.hybrid import handover_margin

__all__ = [
    "SeatingDesign",
    "design_seating",
    "is_seat",
    "overdamped_approach",
    "CORRIDOR_PAD",
    "corridor_clearance",
    "CLEARANCE_FRACTION",
    "corridor_pieces",
    "backoff_distance",
]

CORRIDOR_PAD = 0.1
"""The corridor reaches this fraction of P1's radius beyond P1's swept area (or twice the lateral error the
gain budget allows the vertical push, if more), with P2 cut out."""


CLEARANCE_FRACTION = 0.1
"""The corridor keeps this fraction of the hybrid engine's handover margin away from P2."""


def corridor_clearance(inserting: Part, inserted: Part) -> float:
    """How far the corridor keeps from P2 (length): a tenth of the hybrid engine's handover margin.

    While the exact engine runs (the parts farther apart than the margin) P1 is then wholly inside the
    corridor, and a P2 off its pose by less than the clearance wholly outside it; near the seat, the band
    of P1 within the clearance of P2 feels no dock, which the dock's centre allows for (:func:`_dock_centre`).
    """
    return CLEARANCE_FRACTION * handover_margin(inserting, inserted)


def is_seat(p1_polygon, p2_polygon, direction, size: float) -> bool:
    """Whether P1 at its assembly pose rests against P2 so that moving on along ``direction`` is blocked.

    P1 must touch P2 (distance at most 1e-9 of ``size``) and a further move of 1e-6 of the size along
    ``direction`` must overlap P2: the assembly pose is then a contact configuration, a seat that
    stops the push.
    """
    if p1_polygon.distance(p2_polygon) > 1e-9 * size:
        return False
    step = 1e-6 * size
    u = np.asarray(direction, dtype=float) / float(np.hypot(*direction))
    moved = shapely.affinity.translate(p1_polygon, step * u[0], step * u[1])
    return float(moved.intersection(p2_polygon).area) > 1e-3 * step * size


def overdamped_approach(gap: float, speed: float, density: float, damping: float, beta: float):
    """The distance left to a radial field's centre, ``u(t)``, and its rate, for ``rho u'' + k u' + beta u = 0``.

    Starts at ``u(0) = gap`` moving toward the centre at ``speed``; requires the overdamped or critical
    regime ``k² >= 4 rho beta``. Returns ``(u, du)`` as functions of t, and the slow rate.
    """
    a, w2 = damping / density, beta / density
    disc = a * a - 4.0 * w2
    if disc < -1e-12 * a * a:
        raise PlanningError("overdamped_approach: the field is underdamped")
    root = math.sqrt(max(disc, 0.0))
    slow, fast = 0.5 * (a - root), 0.5 * (a + root)
    if fast - slow <= 1e-9 * a:
        lam = 0.5 * a
        c1 = lam * gap - speed

        def u(t):
            return (gap + c1 * t) * math.exp(-lam * t)

        def du(t):
            return (c1 - lam * (gap + c1 * t)) * math.exp(-lam * t)

        return u, du, lam
    b = (speed - slow * gap) / (fast - slow)
    a_coef = gap - b

    def u(t):
        return a_coef * math.exp(-slow * t) + b * math.exp(-fast * t)

    def du(t):
        return -slow * a_coef * math.exp(-slow * t) - fast * b * math.exp(-fast * t)

    return u, du, slow


@dataclass(frozen=True, eq=False)
class SeatingDesign:
    """The seating push and its docking field (see the module docstring).

    Attributes
    ----------
    push_distance : float
        ``d_p``, what the push is planned for (length).
    seat_distance : float
        ``d``, the distance from the start of the push to the seat.
    standoff : float
        ``b d_p``: how far short of the seat a push gain of ``1 + b`` leaves P1.
    dock_beta : float
        ``beta_d`` (force per area per length).
    dock_center : (2,) array
        ``c*``, world frame.
    dock_start : float
        ``t_dock`` on the stage's clock.
    press_depth : float
        ``delta``: how far past the seat the dock's centre lies, and the most P2 can be pressed away.
    press_force : float
        ``beta_d A1 delta``, the force that holds P1 on its seat at the nominal gain.
    arrival_speed : float
        P1's speed when it reaches the seat, at the nominal gains.
    duration : float
        The stage's duration.
    corridor : tuple of (N, 2) arrays
        Convex pieces of the corridor, world frame, counter-clockwise.
    """

    push_distance: float
    seat_distance: float
    standoff: float
    dock_beta: float
    dock_center: np.ndarray
    dock_start: float
    press_depth: float
    press_force: float
    arrival_speed: float
    duration: float
    corridor: tuple[np.ndarray, ...]


def _push_travel(gamma: float, density: float, damping: float, tau: float):
    """Distance and speed of a push from rest at time t (eq. 17, the FadeOut response)."""
    c, a = gamma / density, damping / density

    def travel(t: float) -> tuple[float, float]:
        d, v = cf.fadeout_response(c, a, tau, t)
        return float(d), float(v)

    return travel


def design_seating(p1: Part, start_polygon, p2_polygon, c_start, c_goal, direction, budget: float,
                   press_depth: float, lateral_pad: float, clearance: float, damping: float,
                   tau: float, settle: float = 0.0) -> SeatingDesign:
    """Plan the seating push and its dock (module docstring).

    Parameters
    ----------
    p1 : Part
        The inserting part.
    start_polygon, p2_polygon : shapely Polygon
        P1 at the start of the push, at its assembly angle, and P2 where the push expects it (world frame).
    c_start, c_goal : (2,) arrays
        P1's centroid at the start and at the assembly pose.
    direction : (2,) array
        The push direction n (unit).
    budget : float
        ``b`` > 0, the relative gain error the seating tolerates (push and dock gains in ``[1 - b, 1 + b]``).
    press_depth : float
        ``delta`` >= 0.
    settle : float
        The stage lasts until the slowest case is within ``delta + settle`` of the dock's centre (>= 0; at least
        one of the two must be > 0).
    lateral_pad : float
        How far the corridor reaches beyond P1's swept area (length), so that a P1 off its line by less
        than that stays wholly inside it and feels a plain radial field (no torque).
    clearance : float
        P2 is cut out of the corridor grown by this (length): the hybrid engine's handover margin, so
        that while the exact engine runs (the parts farther apart than the margin) P1 is wholly inside
        the corridor and a P2 off its pose by less than the margin wholly outside it.
    damping : float
        k.
    tau : float
        The push's FadeOut time scale.
    """
    n = np.asarray(direction, dtype=float)
    n = n / float(np.hypot(*n))
    c_start, c_goal = np.asarray(c_start, dtype=float), np.asarray(c_goal, dtype=float)
    rho, k = p1.density, damping
    a = k / rho
    d = float(np.dot(c_goal - c_start, n))
    d_p = d / (1.0 + 2.0 * budget)
    profile = FadeOut(tau=tau)
    gamma = cf.push_gamma_for_distance(d_p, k, profile)
    standoff = budget * d_p

    # the dock switches on once the coast left at the highest gain is below half the standoff
    high = _push_travel(gamma * (1.0 + budget), rho, k, tau)
    total_high = (1.0 + budget) * d_p
    t_active = profile.duration
    left = total_high - high(t_active)[0]
    t_dock = t_active + max(0.0, math.log(left / (0.5 * standoff)) / a) if left > 0.5 * standoff else t_active

    beta = k * k / (4.0 * rho * (1.0 + budget))
    corridor = corridor_pieces(start_polygon, p2_polygon.buffer(clearance, join_style="mitre", mitre_limit=10.0),
                               c_goal - c_start, n, lateral_pad, p1.radius)
    c_star, press_force = _dock_centre(start_polygon, corridor, c_goal - c_start, press_depth * n, beta)

    # the slowest case: push and dock gains 1 - b, P1 taken at rest where the low push has got to
    low_reach = (1.0 - budget) * _push_travel(gamma, rho, k, tau)(t_dock)[0]
    gap_low = d + press_depth - low_reach
    u_low, _, slow_low = overdamped_approach(gap_low, 0.0, rho, k, beta * (1.0 - budget))
    near = press_depth + settle
    t_reach = 0.0 if gap_low <= near else _first_time(lambda t: u_low(t) - near, 1.0 / slow_low)
    duration = t_dock + t_reach + 1.0 / slow_low

    # the nominal case, for the reported arrival speed
    reach, speed = _push_travel(gamma, rho, k, tau)(t_dock)
    u_nom, du_nom, slow_nom = overdamped_approach(d + press_depth - reach, speed, rho, k, beta)
    t_seat = _first_time(lambda t: u_nom(t) - near, 1.0 / slow_nom)
    arrival = abs(du_nom(t_seat))

    return SeatingDesign(float(d_p), d, float(standoff), float(beta), c_star, float(t_dock), float(press_depth),
                         float(press_force), float(arrival), float(duration), corridor)


def _dock_centre(start_polygon, corridor, to_goal, press, beta: float) -> tuple[np.ndarray, float]:
    """The dock's centre ``c*`` and its press on P1 at the seat.

    The dock acts on the piece of P1 inside the corridor, which ends a clearance short of P2: a radial field
    ``-beta (p - c*)`` on a piece with area ``S_R`` and centroid ``c_R`` has the resultant ``beta S_R (c* - c_R)``
    and the torque ``(c_R - c) × F`` (eq. 6, docs/notes.md), both zero exactly where ``c_R = c*``. So ``c*`` is the
    centroid of the piece when P1 is at its rest pose, ``press`` past the seat: the pair comes to rest there (P2
    pushed along by ``press``). Moved on, the piece's centroid moves on (by at least half as much once P1's front
    leaves the corridor), so the rest is stable. The press is the resultant along the push with P1 on the seat.
    """
    union = shapely.union_all([shapely.Polygon(r) for r in corridor])
    rest = shapely.affinity.translate(start_polygon, *(np.asarray(to_goal) + np.asarray(press)))
    piece = rest.intersection(union)
    c_star = np.array(piece.centroid.coords[0], dtype=float)
    seated = shapely.affinity.translate(start_polygon, *np.asarray(to_goal)).intersection(union)
    n = np.asarray(press, dtype=float)
    length = float(np.hypot(*n))
    along = n / length if length > 0 else n
    force = beta * seated.area * float(np.dot(c_star - np.array(seated.centroid.coords[0]), along))
    return c_star, force


def backoff_distance(p1_vertices: np.ndarray, p2_vertices: np.ndarray, direction, margin: float) -> float:
    """How far P1 must move back against the push ``direction`` (unit) for its front to lie ``margin`` behind P2's
    rear: the overlap of the two parts' extents along the push, plus the margin (vertices in the world frame).
    Moved back that far, P1 is clear of P2 whatever their shapes, and a dock can seat it again from there."""
    n = np.asarray(direction, dtype=float)
    front = float(np.max(np.asarray(p1_vertices, dtype=float) @ n))
    rear = float(np.min(np.asarray(p2_vertices, dtype=float) @ n))
    return max(front - rear, 0.0) + margin


def corridor_pieces(start_polygon, p2_polygon, delta, n, pad: float, size: float) -> tuple[np.ndarray, ...]:
    """Convex pieces of P1's padded swept area with ``p2_polygon`` (P2 grown) cut out, disjoint, world frame.

    Behind the line ``n · p = f`` through P2's nearest point there is no P2, so that part is one convex
    piece (the hull of the swept area there), which holds P1 for most of its approach; beyond it, the
    swept area minus P2 is split into convex pieces.
    """
    grown = start_polygon.buffer(pad, join_style="mitre", mitre_limit=10.0)
    swept = swept_translation(grown, tuple(delta))
    f = float(np.min(np.asarray(shapely.get_coordinates(p2_polygon)) @ n))
    far = 4.0 * (size + float(np.hypot(*delta)) + pad) + abs(f)
    m = np.array([-n[1], n[0]])
    anchor = f * n

    def side(sign: float):
        return shapely.Polygon([anchor + far * m, anchor - far * m, anchor - far * m + sign * far * n,
                                anchor + far * m + sign * far * n])

    behind = clean(swept.convex_hull.intersection(side(-1.0)), size)
    ahead = clean(swept.intersection(side(1.0)).difference(p2_polygon), size)
    return tuple(np.asarray(r, dtype=float) for g in (behind, ahead) for r in convex_decomposition(g)
                 if not g.is_empty)


def _first_time(g, scale: float) -> float:
    """The first t > 0 where a function that starts positive and falls for good crosses zero."""
    hi = scale
    while g(hi) > 0.0:
        hi *= 2.0
        if hi > 1e6 * scale:
            raise PlanningError("seating: the dock never closes the gap")
    return float(optimize.brentq(g, 0.0, hi, xtol=1e-12 * hi))
