"""Rigid-body planar dynamics of parts under force fields with per-area viscous damping.

State layout, frames and units: ``docs/conventions.md``. Each part's state is
``(x, y, theta, vx, vy, omega)``: the world position and velocity of its **centroid**, the angle
of its own frame, and the angular velocity. Poses of the part's frame are derived from it.

Equations of motion (paper eqs. 1–2 with the damping of eqs. 4–5)::

    M  dv/dt     = F(t) - k S v           (F_d = -k S v_c)
    I_z domega/dt = T(t) - k omega I_z / rho (T_d = -k omega I_z / rho)

The integrator is scipy's DOP853 (8th order, adaptive), driven step by step so that it restarts
exactly at every profile breakpoint and at every time a vertex of a part crosses a region
boundary of the field. When a step is found to have crossed a boundary, the crossing time is
located on its dense output and the step is redone up to that time, so no discontinuity of the
resultant's derivative is ever stepped over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Sequence

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError, SimulationError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import drop_collinear
from fieldassembly.geometry.pose import Pose, rotation_matrix
from fieldassembly.interrupts import check_stop
from fieldassembly.physics.fields.base import Field
from fieldassembly.physics.fields.compiled import fast_resultant
from fieldassembly.validators import Bound, check_bounds, number, positive

__all__ = [
    "IntegratorSettings",
    "IntegrationEvent",
    "OverlapReport",
    "Trajectory",
    "MultiTrajectory",
    "simulate",
    "simulate_many",
    "state_from_pose",
    "pose_from_state",
]

STATE_SIZE = 6
MIN_RTOL = 1e-13
"""The smallest relative tolerance accepted: DOP853 cannot resolve less than about 100 ulp."""
MAX_TOL = 1e-2
"""The largest tolerance accepted: above it the step control no longer tracks the dynamics."""
MIN_ATOL = 1e-100
"""The smallest absolute tolerance accepted (relative to the parts' size): below it the step control's
error norms underflow."""


@dataclass(frozen=True)
class IntegratorSettings:
    """Accuracy, bookkeeping and budget settings of the integrator.

    Parameters
    ----------
    rtol : float
        DOP853 relative local error tolerance, in [1e-13, 1e-2]. With the defaults, closed-form
        trajectories are reproduced to about 1e-9 absolute (see ``tests/test_dynamics.py``).
    atol : float
        DOP853 absolute local error tolerance, in (0, 1e-2], *relative to the parts' size*: the
        position and velocity components get ``atol`` times the largest part radius, the angles
        ``atol`` radians. So a scenario scaled in length by any factor is integrated alike.
    max_step : float
        Largest step, in time units.
    overlap_tolerance : float
        Overlap area, as a fraction of the smaller part's area, above which two parts are reported
        as overlapping.
    max_restarts : int
        Cap on restarts at boundary crossings, against a part chattering on a boundary line.
    max_steps : int
        Budget of accepted steps for one call of :func:`simulate_many`; reaching it raises
        :class:`~fieldassembly.errors.SimulationError` instead of running on.

    Raises
    ------
    InvalidFieldError
        For a setting outside its range.
    """

    rtol: float = 1e-11
    atol: float = 1e-12
    max_step: float = math.inf
    overlap_tolerance: float = 1e-9
    max_restarts: int = 100_000
    max_steps: int = 100_000

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "rtol": Bound(float, MIN_RTOL, MAX_TOL),
        "atol": Bound(float, MIN_ATOL, MAX_TOL),
        "overlap_tolerance": Bound(float, 0.0, low_open=True),
        "max_restarts": Bound(int, 1),
        "max_steps": Bound(int, 1),
    }
    """The range of each setting but ``max_step`` (which may be infinite); the scenario's ``integrator`` section is
    built from it."""

    def __post_init__(self) -> None:
        check_bounds(self, "IntegratorSettings", InvalidFieldError)
        if isinstance(self.max_step, bool) or not (isinstance(self.max_step, (int, float)) and self.max_step > 0):
            raise InvalidFieldError(f"IntegratorSettings.max_step: expected a number > 0, got {self.max_step!r}")


@dataclass(frozen=True)
class IntegrationEvent:
    """A restart of the integrator: ``kind`` is ``"breakpoint"`` or ``"boundary"``."""

    time: float
    kind: str
    detail: str


@dataclass(frozen=True)
class OverlapReport:
    """When two parts first overlapped and how much.

    Attributes
    ----------
    parts : (int, int)
        Indices of the two parts.
    first_time : float
        First time the overlap area exceeded the tolerance (bisected to 1e-9 time units).
    max_area, max_area_time : float
        Largest overlap area seen at a recorded step, and when.
    """

    parts: tuple[int, int]
    first_time: float
    max_area: float
    max_area_time: float


def state_from_pose(part: Part, pose, velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 6-vector state of ``part`` placed at ``pose`` with centroid velocity ``(vx, vy, omega)``."""
    pose = Pose.coerce(pose)
    c = part.centroid_world(pose)
    vel = np.asarray(velocity, dtype=float).reshape(3)
    return np.array([c[0], c[1], pose.theta, vel[0], vel[1], vel[2]])


def pose_from_state(part: Part, state: np.ndarray) -> Pose:
    """The frame pose of ``part`` for a 6-vector state."""
    return part.pose_from_centroid(state[:2], state[2])


def _poses_from_states(part: Part, states: np.ndarray) -> np.ndarray:
    theta = states[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    cx, cy = part.centroid
    x = states[:, 0] - (c * cx - s * cy)
    y = states[:, 1] - (s * cx + c * cy)
    return np.stack([x, y, theta], axis=-1)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The recorded motion of one part.

    Attributes
    ----------
    part : Part
    times : (N,) array
        Accepted integrator steps and restart times, increasing.
    states : (N, 6) array
        ``(x, y, theta, vx, vy, omega)`` of the centroid at each time.
    events : tuple of IntegrationEvent
        Where the integrator restarted.
    status : int
        0 when the full duration was simulated, 1 when a terminal user event stopped the run.
    message : str
    t_events, y_events : tuples of arrays
        Per user event, the times where it occurred and the stacked states there (as in
        :func:`scipy.integrate.solve_ivp`).
    """

    part: Part
    times: np.ndarray
    states: np.ndarray
    events: tuple[IntegrationEvent, ...] = ()
    _dense: tuple = field(default=(), repr=False)
    _index: int = field(default=0, repr=False)
    status: int = 0
    message: str = "the full duration was simulated"
    t_events: tuple = ()
    y_events: tuple = ()

    @property
    def poses(self) -> np.ndarray:
        """(N, 3) poses ``(x, y, theta)`` of the part's own frame."""
        return _poses_from_states(self.part, self.states)

    @property
    def centroids(self) -> np.ndarray:
        """(N, 2) world positions of the centroid."""
        return self.states[:, :2]

    @property
    def velocities(self) -> np.ndarray:
        """(N, 3) ``(vx, vy, omega)``."""
        return self.states[:, 3:]

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1].copy()

    @property
    def final_pose(self) -> Pose:
        return pose_from_state(self.part, self.states[-1])

    def state_at(self, time) -> np.ndarray:
        """State(s) at arbitrary time(s) from the integrator's dense output (8th order)."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        slack = 1e-12 * max(1.0, abs(float(self.times[-1])))
        if np.any(t < self.times[0] - slack) or np.any(t > self.times[-1] + slack):
            raise InvalidFieldError(
                f"state_at: time outside [{self.times[0]}, {self.times[-1]}]: {t.min()}..{t.max()}"
            )
        out = np.empty((len(t), STATE_SIZE))
        if not self._dense:
            for k in range(STATE_SIZE):
                out[:, k] = np.interp(t, self.times, self.states[:, k])
            return out if np.ndim(time) else out[0]
        starts = np.array([d[0] for d in self._dense])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        lo = STATE_SIZE * self._index
        for i, ti in enumerate(t):
            t_lo, t_hi, interp = self._dense[idx[i]]
            out[i] = interp(min(max(ti, t_lo), t_hi))[lo:lo + STATE_SIZE]
        return out if np.ndim(time) else out[0]

    def pose_at(self, time) -> np.ndarray:
        """Frame pose(s) ``(x, y, theta)`` at arbitrary time(s)."""
        states = np.atleast_2d(self.state_at(time))
        poses = _poses_from_states(self.part, states)
        return poses if np.ndim(time) else poses[0]


@dataclass(frozen=True, eq=False)
class MultiTrajectory:
    """The recorded motion of several non-interacting parts on one time grid.

    Attributes
    ----------
    times : (N,) array
    trajectories : tuple of Trajectory
        One per part, sharing ``times``.
    overlaps : tuple of OverlapReport
        One per pair of parts that overlapped; empty when none did.
    events : tuple of IntegrationEvent
        Where the integrator restarted (profile breakpoints, region-boundary crossings).
    status, message, t_events, y_events
        The run's outcome and the user events, as for :class:`Trajectory`.
    contact : ContactReport or None
        The contacts between the parts, when a contact engine ran
        (:func:`fieldassembly.physics.hybrid.simulate_hybrid`); None for the exact engine alone.
    """

    times: np.ndarray
    trajectories: tuple[Trajectory, ...]
    overlaps: tuple[OverlapReport, ...]
    events: tuple[IntegrationEvent, ...]
    status: int = 0
    message: str = "the full duration was simulated"
    t_events: tuple = ()
    y_events: tuple = ()
    contact: object = None

    @property
    def overlapped(self) -> bool:
        return bool(self.overlaps)

    @property
    def first_overlap(self) -> OverlapReport | None:
        return min(self.overlaps, key=lambda o: o.first_time) if self.overlaps else None


class _System:
    """Right-hand side and boundary bookkeeping for a set of parts under one field."""

    def __init__(self, parts: Sequence[Part], fld: Field, damping: float):
        self.parts = list(parts)
        self.field = fld
        self.resultant = fast_resultant(fld)
        self.damping = damping
        self.lines = fld.boundaries()
        # the wrench has a kink where a vertex crosses a boundary line, except at a vertex where the ring
        # runs straight on: such vertices are left out of the crossing search (a finely sampled edge
        # would otherwise restart the integrator at each of its points)
        self.vertices = [np.vstack([drop_collinear(r) for r in (p.vertices_local, *p.holes_local)]) - p.centroid
                         for p in self.parts]
        sizes = [len(v) for v in self.vertices for _ in self.lines]
        self._owner = np.repeat(np.arange(len(sizes)), sizes)   # flat index -> (part, line) block
        self._first = np.r_[0, np.cumsum(sizes)[:-1]] if sizes else np.zeros(0, dtype=int)
        self.inv_mass = np.array([1.0 / p.mass for p in self.parts])
        self.inv_inertia = np.array([1.0 / p.inertia for p in self.parts])
        self.decay = np.array([damping / p.density for p in self.parts])
        self.length_scale = max(p.radius for p in self.parts)
        self._constants = [(float(p.centroid[0]), float(p.centroid[1]), 1.0 / p.mass, 1.0 / p.inertia,
                            damping / p.density) for p in self.parts]

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        state = y.tolist()
        for i, part in enumerate(self.parts):
            cx, cy, theta, vx, vy, omega = state[STATE_SIZE * i:STATE_SIZE * (i + 1)]
            lx, ly, inv_mass, inv_inertia, k_rho = self._constants[i]
            c, s = math.cos(theta), math.sin(theta)
            # the frame pose that puts the centroid at (cx, cy): Part.pose_from_centroid, in floats
            fx, fy, torque = self.resultant(part, cx - (c * lx - s * ly), cy - (s * lx + c * ly), theta, t)
            out[STATE_SIZE * i:STATE_SIZE * (i + 1)] = (vx, vy, omega, fx * inv_mass - k_rho * vx,
                                                        fy * inv_mass - k_rho * vy, torque * inv_inertia - k_rho * omega)
        return out

    def distances(self, y: np.ndarray) -> np.ndarray:
        """Signed distances of every vertex of every part to every boundary line, flattened."""
        if not self.lines:
            return np.empty(0)
        out = []
        for i, verts in enumerate(self.vertices):
            s = y[STATE_SIZE * i:STATE_SIZE * (i + 1)]
            world = verts @ rotation_matrix(s[2]).T + s[:2]
            for normal, offset in self.lines:
                out.append(world @ normal - offset)
        return np.concatenate(out)

    def first_crossing(self, interp, t_a: float, t_b: float, y_a: np.ndarray, d_b: np.ndarray,
                       changed: np.ndarray) -> float:
        """The earliest time in ``(t_a, t_b]`` at which a vertex of ``changed`` crosses its line (``t_b`` if none).

        The candidates are tried in the order of their linear estimate, each against the earliest root
        found so far, so that a step past many vertices costs about one root search, not one each.
        """
        d_a = self.distances(y_a)[changed]
        with np.errstate(divide="ignore", invalid="ignore"):
            guess = np.where(d_a != d_b[changed], d_a / (d_a - d_b[changed]), 1.0)
        t_cross = t_b
        for idx in changed[np.argsort(guess, kind="stable")]:
            f = lambda s, idx=idx: self.distance(interp(s), idx)
            fa, fb = f(t_a), f(t_cross)
            if fa == 0.0 or fa * fb > 0:
                continue
            t_cross = brentq(f, t_a, t_cross, xtol=1e-14, rtol=4 * np.finfo(float).eps)
        return t_cross

    def distance(self, y: np.ndarray, index: int) -> float:
        """Entry ``index`` of :meth:`distances` alone (one vertex, one line): the root search's function."""
        block = int(self._owner[index])
        part, line = divmod(block, len(self.lines))
        s = y[STATE_SIZE * part:STATE_SIZE * (part + 1)]
        vertex = self.vertices[part][index - self._first[block]]
        normal, offset = self.lines[line]
        return float((rotation_matrix(s[2]) @ vertex + s[:2]) @ normal - offset)


class _Terminal(Exception):
    """A terminal user event: unwinds the integration loops (internal control flow only)."""


def _event_flags(event) -> tuple[bool, float]:
    return bool(getattr(event, "terminal", False)), float(getattr(event, "direction", 0.0))


class _Integration:
    """One run of :func:`_integrate`: DOP853 stretches between breakpoints and boundary crossings.

    The run's record (times, states, dense pieces, events, user-event roots) grows as it goes;
    :meth:`run` returns it.
    """

    def __init__(self, system: _System, y0: np.ndarray, t0: float, t1: float, settings: IntegratorSettings,
                 on_step, user_events) -> None:
        self.system, self.settings, self.t1 = system, settings, t1
        self.on_step, self.user_events = on_step, tuple(user_events)
        self.stops = sorted({t for t in system.field.breakpoints() if t0 < t < t1} | {t1})
        self.times = [t0]
        self.states = [y0.copy()]
        self.dense: list = []
        self.events: list[IntegrationEvent] = []
        scale = system.length_scale
        self.touch = 1e-9 * scale
        self.atol = settings.atol * np.tile([scale, scale, 1.0, scale, scale, 1.0], len(system.parts))
        self.t, self.y = t0, y0.copy()
        self.restarts = 0
        self.steps = 0
        self.flags = [_event_flags(ev) for ev in self.user_events]
        self.values = [float(ev(t0, y0)) for ev in self.user_events]
        self.t_events: list[list[float]] = [[] for _ in self.user_events]
        self.y_events: list[list[np.ndarray]] = [[] for _ in self.user_events]

    def solver(self, t_a: float, y_a: np.ndarray, t_b: float) -> DOP853:
        settings = self.settings
        return DOP853(self.system.rhs, t_a, y_a, t_b, rtol=settings.rtol, atol=self.atol, max_step=settings.max_step)

    def advance(self, solver) -> None:
        """One DOP853 step, within the step budget, with a failure turned into a SimulationError."""
        self.steps += 1
        if self.steps > self.settings.max_steps:
            raise SimulationError(
                f"the integrator used its budget of {self.settings.max_steps} steps and reached only "
                f"t = {solver.t:.6g} of {self.t1:.6g}; the time scales of the fields, damping and durations are too "
                "far apart (IntegratorSettings.max_steps)")
        check_stop()
        message = solver.step()
        if solver.status == "failed":
            raise SimulationError(f"integration failed at t = {solver.t:.6g}: {message or 'step size too small'}")
        if not np.all(np.isfinite(solver.y)):
            raise SimulationError(f"integration failed at t = {solver.t:.6g}: the state is no longer finite "
                                  "(a pose or velocity overflowed)")

    def user_roots(self, t_prev, t_new, y_new, interp) -> list[tuple[float, int, bool]]:
        """The user events that changed sign over a step, located on its dense output."""
        found = []
        for i, ev in enumerate(self.user_events):
            g1 = float(ev(t_new, y_new))
            g0 = self.values[i]
            terminal, direction = self.flags[i]
            rising, falling = g0 < 0.0 <= g1, g0 > 0.0 >= g1
            if (rising and direction >= 0) or (falling and direction <= 0):
                root = brentq(lambda s, ev=ev: float(ev(s, interp(s))), t_prev, t_new, xtol=1e-14,
                              rtol=4 * np.finfo(float).eps) if g1 != 0.0 else t_new
                found.append((root, i, terminal))
            self.values[i] = g1
        return found

    def record(self, t_prev, y_prev, t_new, y_new, interp) -> None:
        """Record one step; locate user events on its dense output; stop at a terminal one."""
        found = self.user_roots(t_prev, t_new, y_new, interp)
        stop = min((root for root, _, terminal in found if terminal), default=None)
        for root, i, _ in sorted(found):
            if stop is None or root <= stop:
                self.t_events[i].append(root)
                self.y_events[i].append(np.asarray(interp(root), dtype=float))
        if stop is not None:
            t_new, y_new = stop, np.asarray(interp(stop), dtype=float)
        self.dense.append((t_prev, t_new, interp))
        self.times.append(t_new)
        self.states.append(np.array(y_new, dtype=float))
        if self.on_step is not None:
            self.on_step(t_prev, y_prev, t_new, y_new, interp)
        if stop is not None:
            raise _Terminal

    def run_plain(self, t_a, y_a, t_b):
        """Integrate a stretch known to be free of crossings; record its steps."""
        solver = self.solver(t_a, y_a, t_b)
        while solver.status == "running":
            t_prev, y_prev = solver.t, solver.y.copy()
            self.advance(solver)
            self.record(t_prev, y_prev, solver.t, solver.y.copy(), solver.dense_output())
        return solver.y.copy()

    def restart_at(self, t_prev, y_prev, t_cross: float, new_signs) -> np.ndarray:
        """Integrate up to a crossing and restart there; the boundary signs to watch from then on."""
        self.restarts += 1
        if self.restarts > self.settings.max_restarts:
            raise SimulationError(
                f"more than {self.settings.max_restarts} boundary restarts before t = {t_cross:.6g}; "
                "a part is chattering on a region boundary"
            )
        self.y = self.run_plain(t_prev, y_prev, t_cross) if t_cross > t_prev else y_prev
        self.t = t_cross
        at_cross = self.system.distances(self.y)
        near = np.abs(at_cross) <= self.touch
        signs = np.where(near & (new_signs != 0), new_signs, np.sign(at_cross))
        self.events.append(IntegrationEvent(self.t, "boundary", "a vertex crossed a region boundary"))
        return np.where(signs == 0, new_signs, signs)

    def to_stop(self, t_stop: float) -> None:
        """Integrate up to a breakpoint (or the end), restarting at every boundary crossing."""
        signs = np.sign(self.system.distances(self.y))
        while self.t < t_stop:
            solver = self.solver(self.t, self.y, t_stop)
            crossed = False
            while solver.status == "running":
                t_prev, y_prev = solver.t, solver.y.copy()
                self.advance(solver)
                new_d = self.system.distances(solver.y)
                new_signs = np.sign(new_d)
                changed = np.flatnonzero((new_signs != signs) & (new_signs != 0))
                if changed.size == 0:
                    self.record(t_prev, y_prev, solver.t, solver.y.copy(), solver.dense_output())
                    signs = np.where(new_signs != 0, new_signs, signs)
                    continue
                t_cross = self.system.first_crossing(solver.dense_output(), t_prev, solver.t, y_prev, new_d, changed)
                signs = self.restart_at(t_prev, y_prev, t_cross, new_signs)
                crossed = True
                break
            if not crossed:
                self.t, self.y = solver.t, solver.y.copy()

    def run(self):
        status = 0
        try:
            for t_stop in self.stops:
                self.to_stop(t_stop)
                if t_stop < self.t1:
                    self.events.append(IntegrationEvent(t_stop, "breakpoint", "field profile kink"))
        except _Terminal:
            status = 1
        size = len(self.states[0])
        return (np.asarray(self.times), np.asarray(self.states), tuple(self.dense), tuple(self.events), status,
                tuple(np.asarray(v, dtype=float) for v in self.t_events),
                tuple(np.asarray(v, dtype=float).reshape(len(v), size) for v in self.y_events))


def _integrate(system: _System, y0: np.ndarray, t0: float, t1: float, settings: IntegratorSettings,
               on_step=None, user_events=()):
    """Integrate from t0 to t1 restarting at breakpoints and boundary crossings.

    Returns ``(times, states, dense, restarts, status, t_events, y_events)``: status 0 when t1 was
    reached, 1 when a terminal user event stopped the run.
    """
    return _Integration(system, y0, t0, t1, settings, on_step, user_events).run()


def simulate(part: Part, field: Field, pose, damping: float, duration: float,
             velocity=(0.0, 0.0, 0.0), t_start: float = 0.0,
             settings: IntegratorSettings | None = None, events=()) -> Trajectory:
    """Simulate one part under a field.

    Parameters
    ----------
    part : Part
    field : Field
        The world field; its time profiles are read at the simulation time ``t``.
    pose : Pose or (x, y, theta)
        Initial pose of the part's own frame.
    damping : float
        Viscous damping per unit area k, > 0 (eqs. 3–5).
    duration : float
        Simulated time span, > 0; the run covers ``[t_start, t_start + duration]``.
    velocity : (vx, vy, omega)
        Initial centroid velocity and angular velocity.
    t_start : float
        Time at which the run starts (the profiles' clock).
    settings : IntegratorSettings, optional
    events : sequence of callables
        User events, as in :func:`scipy.integrate.solve_ivp` (see :func:`simulate_many`).

    Returns
    -------
    Trajectory
        Its ``status``, ``message``, ``t_events`` and ``y_events`` report the run and the events.

    Examples
    --------
    >>> from fieldassembly.physics.fields import Curl, FadeOut
    >>> sq = Part([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    >>> traj = simulate(sq, Curl(beta=1.651163, profile=FadeOut()), (0, 0, 0), damping=0.3, duration=200)
    >>> round(float(traj.poses[-1, 2]), 5)  # eq. 15: beta (pi - 2) / (2 k) = pi
    3.14159
    """
    result = simulate_many([part], field, [pose], damping, duration, velocities=[velocity],
                           t_start=t_start, settings=settings, events=events)
    return result.trajectories[0]


def simulate_many(parts: Sequence[Part], field: Field, poses, damping: float, duration: float,
                  velocities=None, t_start: float = 0.0, settings: IntegratorSettings | None = None,
                  events=()) -> MultiTrajectory:
    """Simulate several non-interacting parts under one world field and watch for overlaps.

    Parameters are those of :func:`simulate`, one pose (and velocity) per part. Parts do not
    interact; when two overlap, the first time and the largest area are reported in
    :attr:`MultiTrajectory.overlaps`.

    ``events`` are callables ``g(t, y)`` of the time and the stacked state (``6 × parts`` values,
    ``docs/conventions.md``), in the manner of :func:`scipy.integrate.solve_ivp`: a sign change of
    ``g`` within a step is located on the step's dense output (``brentq``, to 1e-14); an optional
    attribute ``direction`` (+1 rising only, -1 falling only, 0 both) filters them, and an event
    whose attribute ``terminal`` is true stops the run there. The result's ``status`` is 0 when the
    full duration was simulated and 1 when a terminal event stopped it; ``t_events`` and
    ``y_events`` list, per event, the times and states where it occurred.
    """
    settings = settings or IntegratorSettings()
    k = positive(damping, "damping", InvalidFieldError)
    parts = list(parts)
    for i, p in enumerate(parts):
        if not isinstance(p, Part):
            raise InvalidGeometryError(f"parts[{i}]: expected a Part, got {type(p).__name__}")
    if not isinstance(field, Field):
        raise InvalidFieldError(f"field: expected a Field, got {type(field).__name__}")
    duration = positive(duration, "duration", InvalidFieldError)
    poses = list(poses)
    if len(poses) != len(parts):
        raise InvalidFieldError(f"poses: expected {len(parts)} poses, got {len(poses)}")
    events = tuple(events)
    for i, ev in enumerate(events):
        if not callable(ev):
            raise InvalidFieldError(f"events[{i}]: expected a callable g(t, y), got {type(ev).__name__}")
    velocities = [(0.0, 0.0, 0.0)] * len(parts) if velocities is None else list(velocities)
    y0 = np.concatenate([state_from_pose(p, q, v) for p, q, v in zip(parts, poses, velocities)])
    system = _System(parts, field, k)
    watcher = _OverlapWatcher(parts, settings.overlap_tolerance) if len(parts) > 1 else None
    if watcher is not None:
        watcher.check_start(float(t_start), y0)
    t0 = number(t_start, "t_start", InvalidFieldError)
    times, states, dense, restarts, status, t_events, y_events = _integrate(
        system, y0, t0, t0 + duration, settings,
        on_step=None if watcher is None else watcher.on_step, user_events=events,
    )
    message = ("the full duration was simulated" if status == 0 else
               f"a terminal event stopped the run at t = {times[-1]:.9g}")
    trajectories = tuple(
        Trajectory(p, times, states[:, STATE_SIZE * i:STATE_SIZE * (i + 1)], restarts, dense, i, status, message,
                   t_events, y_events)
        for i, p in enumerate(parts)
    )
    overlaps = () if watcher is None else watcher.reports()
    return MultiTrajectory(times, trajectories, overlaps, restarts, status, message, t_events, y_events)


class _OverlapWatcher:
    """Tracks pairwise overlap areas along the integration."""

    def __init__(self, parts: Sequence[Part], tolerance: float):
        self.parts = list(parts)
        self.pairs = [(i, j) for i in range(len(parts)) for j in range(i + 1, len(parts))]
        self.threshold = {
            (i, j): tolerance * min(parts[i].area, parts[j].area) for i, j in self.pairs
        }
        self.reach = {(i, j): parts[i].radius + parts[j].radius for i, j in self.pairs}
        self.first: dict[tuple[int, int], float] = {}
        self.max_area: dict[tuple[int, int], tuple[float, float]] = {}

    def area(self, pair: tuple[int, int], y: np.ndarray) -> float:
        i, j = pair
        si, sj = y[STATE_SIZE * i:STATE_SIZE * i + 3], y[STATE_SIZE * j:STATE_SIZE * j + 3]
        if math.hypot(si[0] - sj[0], si[1] - sj[1]) >= self.reach[pair]:
            return 0.0
        pi = self.parts[i].polygon_world(self.parts[i].pose_from_centroid(si[:2], si[2]))
        pj = self.parts[j].polygon_world(self.parts[j].pose_from_centroid(sj[:2], sj[2]))
        return float(pi.intersection(pj).area)

    def check_start(self, t: float, y: np.ndarray) -> None:
        for pair in self.pairs:
            a = self.area(pair, y)
            if a > self.threshold[pair]:
                self.first[pair] = t
                self.max_area[pair] = (a, t)

    def on_step(self, t_prev, y_prev, t, y, interp) -> None:
        for pair in self.pairs:
            a = self.area(pair, y)
            if a > self.threshold[pair]:
                if pair not in self.first:
                    lo, hi = t_prev, t
                    for _ in range(64):
                        if hi - lo <= 1e-9 * max(1.0, abs(hi)):
                            break
                        mid = 0.5 * (lo + hi)
                        if self.area(pair, interp(mid)) > self.threshold[pair]:
                            hi = mid
                        else:
                            lo = mid
                    self.first[pair] = hi
                if a > self.max_area.get(pair, (0.0, t))[0]:
                    self.max_area[pair] = (a, t)

    def reports(self) -> tuple[OverlapReport, ...]:
        return tuple(
            OverlapReport(pair, self.first[pair], *self.max_area[pair]) for pair in self.pairs if pair in self.first
        )
