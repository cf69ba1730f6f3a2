"""What a contact run reports: contact points, the run, the final contact state.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import cached_property

import numpy as np

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import STATE_SIZE

__all__ = ["ContactPoint", "ContactRun", "ContactState", "classify_contact"]


_OPPOSING_COS = math.cos(math.pi / 4)


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ContactPoint:
    """One contact point found by the solver.

    Attributes
    ----------
    time : float
        End time of the step that found it (time units).
    point_world : (2,) array
        The midpoint of the two surface points, world frame.
    normal_world : (2,) array
        Unit contact normal, pointing from part ``parts[0]`` into part ``parts[1]``.
    impulse : float
        The solver's accumulated normal impulse at this point over the step (force × time, >= 0). It is
        the impulse the step applied when the step length did not change; pymunk warm-starts a contact
        with its previous impulse scaled by ``h / h_prev``.
    depth : float
        Penetration (length); > 0 means overlapping. A resting contact sits at about the slop.
    parts : (int, int)
        The two parts, lower index first: ``0 .. P-1`` are the dynamic parts in the order given, ``P ..``
        the static parts.
    """

    time: float
    point_world: np.ndarray
    normal_world: np.ndarray
    impulse: float
    depth: float
    parts: tuple[int, int]


_CONTACT_COLUMNS = 9   # step, px, py, nx, ny, impulse, depth, part_a, part_b


def _contact_points(rows: np.ndarray, times: np.ndarray) -> tuple[ContactPoint, ...]:
    return tuple(
        ContactPoint(float(times[int(r[0])]), np.array(r[1:3]), np.array(r[3:5]), float(r[5]), float(r[6]),
                     (int(r[7]), int(r[8])))
        for r in rows
    )


@dataclass(frozen=True, eq=False)
class ContactRun:
    """The recorded motion of a contact simulation, one row per engine step.

    Attributes
    ----------
    parts : tuple of Part
        The dynamic parts, in state order.
    static_parts : tuple of (Part, Pose)
        The fixed obstacles.
    times : (N,) array
        Step times, from ``t_start``.
    states : (N, 6 P) array
        ``(x, y, theta, vx, vy, omega)`` of each part's centroid, stacked as in :mod:`fieldassembly.physics.dynamics`.
    wrenches : (N, 3 P) array
        ``(Fx, Fy, T)`` of the field on each part: row i is the resultant held over the step that starts at
        ``times[i]``; the last row is the resultant at the final state and time.
    first_contact_time : float or None
        End time of the first step that found a contact.
    max_penetration : float
        Largest geometric overlap of the parts at the end of a step in contact, after the solver's correction
        (length; 0 without contact; :meth:`~fieldassembly.physics.contact.engine._Engine.overlap_depth`). The
        contact points' own ``depth`` is the overlap pymunk found before the step's solve.
    status : str
        Why the run stopped: ``"duration"`` (reached ``t_end``), ``"separated"``, ``"settled"`` or ``"seated"``.
    final_contact : tuple of ContactPoint
        The contacts found by the last step.
    damping : float
        k, per unit area.
    slop : float
        The collision slop used (length).
    settings : ContactSettings
    contact_table : (K, 9) array
        Every contact point of the run, one row each: step index (into ``times``), point x, y, normal x, y,
        impulse, depth, and the two part indices. :attr:`contacts` is built from it on first use.
    """

    parts: tuple[Part, ...]
    static_parts: tuple[tuple[Part, Pose], ...]
    times: np.ndarray
    states: np.ndarray
    wrenches: np.ndarray
    first_contact_time: float | None
    max_penetration: float
    status: str
    final_contact: tuple[ContactPoint, ...]
    damping: float
    slop: float
    settings: ContactSettings
    contact_table: np.ndarray = dataclass_field(repr=False)

    @cached_property
    def contacts(self) -> tuple[tuple[ContactPoint, ...], ...]:
        """Per recorded step (length N), the contact points found at the poses of ``states[i]``.

        The first entry is empty: no step has run yet at ``t_start``.
        """
        table = self.contact_table
        steps = table[:, 0].astype(int) if len(table) else np.empty(0, dtype=int)
        bounds = np.searchsorted(steps, np.arange(len(self.times) + 1))
        return tuple(_contact_points(table[bounds[i]:bounds[i + 1]], self.times) for i in range(len(self.times)))

    def largest_impacts(self, count: int) -> tuple[ContactPoint, ...]:
        """The ``count`` contact points of the run with the largest normal impulses, in the order of ``contacts``
        among equal impulses (a stable sort of the table; only the points returned are built)."""
        table = self.contact_table
        order = np.argsort(-table[:, 5], kind="stable")[:count] if len(table) else np.empty(0, dtype=int)
        return _contact_points(table[order], self.times)

    @property
    def steps(self) -> int:
        """Number of engine steps taken."""
        return len(self.times) - 1

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1].copy()

    def state_at(self, time) -> np.ndarray:
        """State(s) at arbitrary time(s) in ``[times[0], times[-1]]``, by linear interpolation."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        if np.any(t < self.times[0]) or np.any(t > self.times[-1]):
            raise InvalidFieldError(
                f"state_at: time outside [{self.times[0]}, {self.times[-1]}]: {t.min()}..{t.max()}")
        out = np.empty((len(t), self.states.shape[1]))
        for k in range(self.states.shape[1]):
            out[:, k] = np.interp(t, self.times, self.states[:, k])
        return out if np.ndim(time) else out[0]

    def poses(self, index: int) -> np.ndarray:
        """(N, 3) frame poses ``(x, y, theta)`` of dynamic part ``index``."""
        part = self.parts[index]
        s = self.states[:, STATE_SIZE * index:STATE_SIZE * index + 3]
        c, sn = np.cos(s[:, 2]), np.sin(s[:, 2])
        cx, cy = part.centroid
        return np.stack([s[:, 0] - (c * cx - sn * cy), s[:, 1] - (sn * cx + c * cy), s[:, 2]], axis=-1)

    @property
    def final_poses(self) -> tuple[Pose, ...]:
        """Frame pose of each dynamic part at the end."""
        return tuple(Pose(*self.poses(i)[-1]) for i in range(len(self.parts)))

    @property
    def kinetic_energy(self) -> np.ndarray:
        """(N,) total kinetic energy ``sum(M v²/2 + I_z omega²/2)`` of the dynamic parts."""
        total = np.zeros(len(self.times))
        for i, part in enumerate(self.parts):
            s = self.states[:, STATE_SIZE * i:STATE_SIZE * (i + 1)]
            total += 0.5 * part.mass * (s[:, 3] ** 2 + s[:, 4] ** 2) + 0.5 * part.inertia * s[:, 5] ** 2
        return total


# ----------------------------------------------------------------------------------------------
# Contact state at the end of a run
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ContactState:
    """How the parts stand at the end of a run.

    Attributes
    ----------
    kind : str
        ``"free"``: no contact. In contact: ``"moving"`` (some speed above the tolerance), ``"stuck"``
        (every speed below it while the field still exerts a non-zero resultant: wedged, jammed, or
        pressed home), ``"resting"`` (every speed below it and no resultant).
    point_count : int
        Contact points at the end.
    loaded_point_count : int
        Of those, the points that carried a normal impulse above ``impulse_tolerance``.
    opposing : bool
        Whether some dynamic part has two loaded contact points whose normals, seen from that part, are
        opposed by more than 135° (two-point contact on opposing faces, as in Whitney's wedging).
    max_speed : float
        Largest ``max(|v|, |omega| r)`` over the dynamic parts (length per time).
    applied_force, applied_torque : float
        Largest ``|F|`` and ``|T|`` of the field on a part at the end.
    penetration : float
        Largest depth of the final contacts.
    contacts : tuple of ContactPoint
        The final contacts.
    """

    kind: str
    point_count: int
    loaded_point_count: int
    opposing: bool
    max_speed: float
    applied_force: float
    applied_torque: float
    penetration: float
    contacts: tuple[ContactPoint, ...]


def classify_contact(run: ContactRun, speed_tolerance: float | None = None,
                     impulse_tolerance: float = 0.0) -> ContactState:
    """Say whether the parts end free, moving, stuck or resting, with the contact geometry.

    Parameters
    ----------
    run : ContactRun
    speed_tolerance : float, optional
        Speeds below this count as zero (length per time); default ``run.slop`` per unit time.
    impulse_tolerance : float
        Normal impulses above this count as loading a contact point (force × time), >= 0.

    Returns
    -------
    ContactState
        The lead's seated / wedged / jammed verdict follows from it and the goal tolerance: a stuck pair
        short of the goal with ``opposing`` two-point contact is wedged or jammed; a stuck or resting
        pair within the goal tolerance is seated.

    Examples
    --------
    >>> from fieldassembly.geometry import Part
    >>> from fieldassembly.physics.contact import simulate_contact
    >>> from fieldassembly.physics.fields import Push
    >>> sq = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> run = simulate_contact([sq], Push(0.0), [0.5, 0.5, 0, 0, 0, 0], damping=0.3, t_start=0, t_end=1)
    >>> classify_contact(run).kind
    'free'
    """
    if not isinstance(run, ContactRun):
        raise InvalidFieldError(f"classify_contact.run: expected a ContactRun, got {type(run).__name__}")
    tol = run.slop if speed_tolerance is None else float(speed_tolerance)
    if not (math.isfinite(tol) and tol > 0):
        raise InvalidFieldError(f"classify_contact.speed_tolerance: expected a number > 0, got {speed_tolerance!r}")
    if not (math.isfinite(float(impulse_tolerance)) and impulse_tolerance >= 0):
        raise InvalidFieldError(
            f"classify_contact.impulse_tolerance: expected a number >= 0, got {impulse_tolerance!r}")
    final = run.states[-1]
    speeds = []
    for i, part in enumerate(run.parts):
        s = final[STATE_SIZE * i:STATE_SIZE * (i + 1)]
        speeds.append(max(math.hypot(s[3], s[4]), abs(s[5]) * part.radius))
    max_speed = max(speeds)
    w = run.wrenches[-1].reshape(len(run.parts), 3)
    force = float(np.max(np.hypot(w[:, 0], w[:, 1])))
    torque = float(np.max(np.abs(w[:, 2])))
    contacts = run.final_contact
    loaded = [c for c in contacts if c.impulse > impulse_tolerance]
    opposing = False
    for i in range(len(run.parts)):
        normals = []
        for c in loaded:
            if c.parts[0] == i:
                normals.append(c.normal_world)
            elif c.parts[1] == i:
                normals.append(-c.normal_world)
        for a in range(len(normals)):
            for b in range(a + 1, len(normals)):
                if float(normals[a] @ normals[b]) < -_OPPOSING_COS:
                    opposing = True
    if not contacts:
        kind = "free"
    elif max_speed >= tol:
        kind = "moving"
    elif force > 0.0 or torque > 0.0:
        kind = "stuck"
    else:
        kind = "resting"
    penetration = max((c.depth for c in contacts), default=0.0)
    return ContactState(kind, len(contacts), len(loaded), opposing, max_speed, force, torque, penetration, contacts)
