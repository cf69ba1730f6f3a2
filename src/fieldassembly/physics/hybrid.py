"""Hybrid stepping: the exact integrator while the parts are apart, the contact engine near contact.

Conventions: ``docs/conventions.md``. :func:`simulate_hybrid` runs two parts under one field:

1. **Apart** — :func:`fieldassembly.physics.dynamics.simulate_many` (DOP853, exact resultants, restarts at
   every kink) with a terminal event on the distance between the parts: the run stops exactly
   when it falls to the handover margin (located by ``brentq`` on the step's dense output).
2. **Near contact** — :func:`fieldassembly.physics.contact.simulate_contact` (pymunk for the contacts,
   exact field resultants and exact per-area damping) from that state, until the parts separate
   by twice the margin (the hysteresis keeps the engines from chattering), or until the rest of
   the motion is a free decay that can be finished in closed form (below), or the end.
3. **Settled** — once every field is off and the free decay of each part would change the relative
   pose of the pair by less than a hundredth of the tolerance (``settle_drift``, ``settle_angle``),
   both parts are finished exactly: ``c(t) = c + v (1 - e^{-a t})/a``, ``theta(t) = theta + omega
   (1 - e^{-a t})/a`` with ``a = k/rho`` (docs/notes.md, per-area damping). No contact force is then
   needed to keep the relative pose, so the closed form is the physics, not an approximation of it.

The result is a :class:`~fieldassembly.physics.dynamics.MultiTrajectory` like the exact engine's, whose
dense output covers every segment (DOP853 where exact, linear between contact-engine steps, closed
form at the end) and whose :attr:`~fieldassembly.physics.dynamics.MultiTrajectory.contact` reports the
contacts (:class:`ContactReport`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.part import Part
from fieldassembly.physics.contact.engine import simulate_contact
from fieldassembly.physics.contact.records import ContactPoint, ContactRun, ContactState, classify_contact
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import (
    STATE_SIZE,
    IntegratorSettings,
    MultiTrajectory,
    Trajectory,
    simulate_many,
    state_from_pose,
)
from fieldassembly.physics.fields.base import Field
from fieldassembly.validators import positive

__all__ = ["ContactReport", "simulate_hybrid", "gap_event", "handover_margin", "HANDOVER_FRACTION", "HANDOVER_SLOPS"]

HANDOVER_FRACTION = 0.002
"""Default handover margin, as a fraction of the larger part's radius."""

HANDOVER_SLOPS = 4.0
"""The execution's hand-over gap in collision slops (at most the margin): the exact engines run until the parts
are this close, the contact engine from there (:func:`fieldassembly.assembly.execution.contact_gap`)."""


def handover_margin(*parts: Part) -> float:
    """The distance between the parts at which the contact engine takes over (length):
    :data:`HANDOVER_FRACTION` of the larger part's radius."""
    return HANDOVER_FRACTION * max(p.radius for p in parts)


@dataclass(frozen=True, eq=False)
class ContactReport:
    """The contacts of a hybrid run.

    Attributes
    ----------
    runs : tuple of ContactRun
        The contact-engine segments, in time order.
    slop : float
        The collision slop (length): a resting contact sits at about this depth.
    final : ContactState or None
        How the pair stands at the end of the last segment, when the run ended in contact.
    """

    runs: tuple[ContactRun, ...]
    slop: float
    final: ContactState | None

    @property
    def first_contact_time(self) -> float | None:
        times = [r.first_contact_time for r in self.runs if r.first_contact_time is not None]
        return min(times) if times else None

    @property
    def max_penetration(self) -> float:
        return max((r.max_penetration for r in self.runs), default=0.0)

    @property
    def touched(self) -> bool:
        return self.first_contact_time is not None

    def largest_impacts(self, count: int = 8) -> tuple[ContactPoint, ...]:
        """The contact points that carried the largest normal impulses (for figures and reports)."""
        # each run's own largest, then the largest of those: the same points as a stable sort of all of them
        points = [p for r in self.runs for p in r.largest_impacts(count)]
        return tuple(sorted(points, key=lambda p: -p.impulse)[:count])

    def to_dict(self) -> dict:
        final = self.final
        return {
            "touched": self.touched,
            "first_contact_time": self.first_contact_time,
            "max_penetration": self.max_penetration,
            "slop": self.slop,
            "engine_steps": int(sum(r.steps for r in self.runs)),
            "final": None if final is None else {
                "kind": final.kind, "points": final.point_count, "loaded_points": final.loaded_point_count,
                "opposing": final.opposing, "penetration": final.penetration,
                "contacts": [{"point": p.point_world.tolist(), "normal": p.normal_world.tolist(),
                              "impulse": p.impulse, "depth": p.depth} for p in final.contacts]},
            "impacts": [{"time": p.time, "point": p.point_world.tolist(), "normal": p.normal_world.tolist(),
                         "impulse": p.impulse, "depth": p.depth} for p in self.largest_impacts()],
        }


def gap_event(parts: Sequence[Part], margin: float):
    """An integrator event: the distance between parts 0 and 1 minus ``margin`` (falling, terminal).

    A cheap lower bound (centroid distance minus both radii) decides while the parts are far apart;
    near each other the exact polygon distance (:func:`fieldassembly.physics.polygon_kernels.distance_function`, the
    batch engine's too) is used, which is continuous where the event can cross zero.
    """
    from fieldassembly.physics import polygon_kernels

    a, b = parts[0], parts[1]
    reach = a.radius + b.radius
    distance = polygon_kernels.distance_function([a.vertices_local, *a.holes_local], [b.vertices_local, *b.holes_local])
    (ax, ay), (bx, by) = (float(v) for v in a.centroid), (float(v) for v in b.centroid)

    def frame(s: np.ndarray, cx: float, cy: float) -> tuple[float, float, float]:
        c, sn = math.cos(s[2]), math.sin(s[2])
        return (s[0] - (c * cx - sn * cy), s[1] - (sn * cx + c * cy), s[2])

    def gap(t: float, y: np.ndarray) -> float:
        s1, s2 = y[:STATE_SIZE], y[STATE_SIZE:2 * STATE_SIZE]
        bound = math.hypot(s1[0] - s2[0], s1[1] - s2[1]) - reach
        if bound > margin:
            return bound - margin
        return distance(frame(s1, ax, ay), frame(s2, bx, by)) - margin

    gap.terminal = True
    gap.direction = -1.0
    return gap


class _Segment:
    """Linear interpolation between contact-engine steps, as a dense output over [t0, t1]."""

    def __init__(self, times: np.ndarray, states: np.ndarray):
        self.times, self.states = times, states

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        out = np.array([np.interp(t, self.times, self.states[:, k]) for k in range(self.states.shape[1])])
        return out


class _Decay:
    """The closed-form free decay of every part from a state at ``t0`` (no field, no contact)."""

    def __init__(self, t0: float, y0: np.ndarray, rates: np.ndarray):
        self.t0, self.y0, self.rates = t0, y0.copy(), rates

    def __call__(self, t):
        tau = np.maximum(np.asarray(t, dtype=float) - self.t0, 0.0)
        out = np.empty((len(self.y0),) + np.shape(tau))
        for i, a in enumerate(self.rates):
            s = self.y0[STATE_SIZE * i:STATE_SIZE * (i + 1)]
            left = -np.expm1(-a * tau) / a
            decay = np.exp(-a * tau)
            for k in range(3):
                out[STATE_SIZE * i + k] = s[k] + s[k + 3] * left
                out[STATE_SIZE * i + 3 + k] = s[k + 3] * decay
        return out


def _settled_when(parts: Sequence[Part], rates: np.ndarray, drift: float, angle: float):
    """Stop the contact engine once the free decay cannot move the relative pose by more than the tolerances."""
    r1 = parts[0].radius

    def settled(t: float, y: np.ndarray) -> bool:
        s1, s2 = y[:STATE_SIZE], y[STATE_SIZE:2 * STATE_SIZE]
        a1, a2 = rates[0], rates[1]
        lever = math.hypot(s1[0] - s2[0], s1[1] - s2[1])
        turn = abs(s1[5] / a1 - s2[5] / a2)
        move = (math.hypot(s1[3] / a1 - s2[3] / a2, s1[4] / a1 - s2[4] / a2) + lever * abs(s2[5]) / a2 + r1 * turn)
        return move < drift and turn < angle

    return settled


def simulate_hybrid(parts: Sequence[Part], field: Field, poses, damping: float, duration: float, velocities=None,
                    t_start: float = 0.0, settings: IntegratorSettings | None = None,
                    contact: ContactSettings | None = None, margin: float | None = None,
                    settle_drift: float = 1e-5, settle_angle: float = 1e-5, events=()) -> MultiTrajectory:
    """Simulate two parts under a field with contact between them (see the module docstring).

    Parameters
    ----------
    parts : (Part, Part)
        P1 and P2 (the contact engine's pair friction and restitution act between them).
    field, poses, damping, duration, velocities, t_start, settings, events
        As for :func:`fieldassembly.physics.dynamics.simulate_many`; ``events`` are evaluated in the exact
        segments only (the execution also reads the recorded states of the contact segments).
    contact : ContactSettings, optional
        Restitution, friction, slop and step rule of the contact engine.
    margin : float, optional
        Handover distance (length); default :data:`HANDOVER_FRACTION` of the larger radius.
    settle_drift, settle_angle : float
        The settled test (length and radians): what the remaining free decay may still change of
        the relative pose. The execution passes a hundredth of the assembly tolerance.

    Returns
    -------
    MultiTrajectory
        With :attr:`~fieldassembly.physics.dynamics.MultiTrajectory.contact` set.
    """
    parts = list(parts)
    if len(parts) != 2:
        raise InvalidFieldError(f"simulate_hybrid.parts: expected two parts (P1, P2), got {len(parts)}")
    contact = contact or ContactSettings()
    settings = settings or IntegratorSettings()
    k = positive(damping, "damping", InvalidFieldError)
    duration = positive(duration, "duration", InvalidFieldError)
    margin = handover_margin(*parts) if margin is None else positive(margin, "simulate_hybrid.margin",
                                                                       InvalidFieldError)
    velocities = [(0.0, 0.0, 0.0)] * 2 if velocities is None else list(velocities)
    y = np.concatenate([state_from_pose(p, q, v) for p, q, v in zip(parts, poses, velocities)])
    rates = np.array([k / p.density for p in parts])
    t, t_end = float(t_start), float(t_start) + duration
    proximity = gap_event(parts, margin)
    settled = _settled_when(parts, rates, settle_drift, settle_angle)
    times, states, dense, restarts, overlaps, runs = [np.array([t])], [y[None, :]], [], [], [], []
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]
    final_state: ContactState | None = None
    while t < t_end:
        poses_now = [parts[i].pose_from_centroid(y[STATE_SIZE * i:STATE_SIZE * i + 2], y[STATE_SIZE * i + 2])
                     for i in range(2)]
        if proximity(t, y) > 0:
            exact = simulate_many(parts, field, poses_now, k, t_end - t, velocities=[y[3:6], y[9:12]], t_start=t,
                                  settings=settings, events=(proximity, *events))
            times.append(exact.times[1:])
            states.append(np.hstack([tr.states[1:] for tr in exact.trajectories]))
            dense.extend(exact.trajectories[0]._dense)
            restarts.extend(exact.events)
            overlaps.extend(exact.overlaps)
            for i in range(len(events)):
                t_events[i].extend(exact.t_events[i + 1])
                y_events[i].extend(exact.y_events[i + 1])
            final_state = None
            t = float(exact.times[-1])
            y = np.concatenate([tr.final_state for tr in exact.trajectories])
            if exact.status == 0:
                break
        run = simulate_contact(parts, field, y, k, t, t_end, contact, separation_margin=2.0 * margin,
                               settled=settled, seat_drift=settle_drift)
        runs.append(run)
        if len(run.times) > 1:
            times.append(run.times[1:])
            states.append(run.states[1:])
            dense.append((float(run.times[0]), float(run.times[-1]), _Segment(run.times, run.states)))
        t = float(run.times[-1])
        y = run.final_state
        final_state = classify_contact(run)
        if run.status == "settled" and t < t_end:
            tail = _Decay(t, y, rates)
            dense.append((t, t_end, tail))
            times.append(np.array([t_end]))
            states.append(tail(t_end)[None, :])
            y = states[-1][-1]
            t = t_end
    all_times = np.concatenate(times)
    all_states = np.vstack(states)
    slop = runs[0].slop if runs else contact.slop_fraction * min(p.radius for p in parts)
    report = ContactReport(tuple(runs), slop, final_state)
    te = tuple(np.asarray(v, dtype=float) for v in t_events)
    ye = tuple(np.asarray(v, dtype=float).reshape(len(v), len(y)) for v in y_events)
    trajectories = tuple(Trajectory(p, all_times, all_states[:, STATE_SIZE * i:STATE_SIZE * (i + 1)],
                                    tuple(restarts), tuple(dense), i, 0, "the full duration was simulated", te, ye)
                         for i, p in enumerate(parts))
    return MultiTrajectory(all_times, trajectories, tuple(overlaps), tuple(restarts), 0,
                           "the full duration was simulated", te, ye, report)
