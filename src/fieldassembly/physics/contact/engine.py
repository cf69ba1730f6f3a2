"""Contact between parts: pymunk (Chipmunk2D, double precision) solves the contacts, the field physics stays exact.

Frames, units, the state layout and the paper's symbols are in ``docs/conventions.md``. The engine sits
beside the exact integrator of :mod:`fieldassembly.physics.dynamics` and reports the same state layout: per part
``(x, y, theta, vx, vy, omega)`` of the **centroid**, stacked.

How a step of length ``h`` is taken
-----------------------------------
1. **Field resultant.** Before the step, the exact resultant ``field.wrench(part, pose, t)`` of
   :mod:`fieldassembly.physics.fields` (straddling parts included) is evaluated for every dynamic part at the
   step's midpoint, ``t + h/2``, and at the pose extrapolated there with the current velocity. It is held
   over the step. Sampling at the midpoint rather than at the start makes the impulse of a time-varying
   profile second-order accurate: held at the start, a FadeOut push would deliver ``h/2 · gamma S`` too
   much impulse, a relative error of about ``h`` in the push distance of eq. 17.
2. **Exact per-area damping** (docs/notes.md, "Model": ``F_d = -k S v``, ``T_d = -k omega I_z / rho``). Both
   rates decay as ``exp(-a t)`` with ``a = k / rho``, the part's own rate. A force ``F`` held over the step
   gives the exact velocity ``v' = v e^{-a h} + (F/M) h (1 - e^{-a h})/(a h)`` (docs/contact.md, "Exact damping
   inside a step"), and likewise ``omega'`` with ``T / I_z``. The engine computes ``v'`` itself and hands
   pymunk the force ``M (v' - v) / h`` with ``space.damping = 1``: pymunk's built-in velocity update
   ``v + (f / M) h`` then lands exactly on ``v'`` and zeroes ``body.force`` and ``body.torque`` after the
   step, so nothing accumulates (docs/contact.md, "pymunk pitfalls"). This is the per-body damping of a
   Python ``velocity_func`` without a Python call inside ``Space.step``.
3. **Positions.** ``Space.step`` moves the positions first, with the velocity from the end of the
   previous step (docs/contact.md): ``x + h v``, a first-order rule whose error docs/contact.md measured at 5.4e-3
   after 5 time units. After the step the engine moves each body on to the exact free-flight position
   ``x + h (v phi1 + A h phi2)`` (``A`` the held acceleration, ``phi1 = (1 - e^{-ah})/(ah)``,
   ``phi2 = (ah - 1 + e^{-ah})/(ah)²``), plus ``h (phi2/phi1) du`` for the velocity change ``du`` the
   contact impulses made, i.e. the contact impulse spread over the step like a held force (about
   ``h du / 2``, the trapezoidal rule). Free flight is then exact, a resting contact does not drift (the
   contact cancels the push's displacement exactly), and an impact takes back about half a step of
   travel (it happened inside the step). The impulses, friction and restitution are pymunk's, with its
   default solver and iterations.
4. **Passive contacts.** A step's contact velocity change is scaled down, if ever, so that it adds no
   kinetic energy: pymunk's solver with friction can return a face impact at e = 1 about 4e-4 faster
   than it came in (:func:`fieldassembly.physics.contact.stepping._keep_contacts_passive`).
5. **Contacts** are read in a ``post_solve`` callback: for each contact point its world position, normal,
   accumulated normal impulse and penetration depth. pymunk 7 exposes only an arbiter's total impulse;
   the per-point values are read from its contact records (``arbiter._arbiter.contacts[k].jnAcc``, the
   fields pymunk's own pickling reads), which is why the dependency is pinned below pymunk 8.

Bodies
------
Each part becomes one dynamic pymunk ``Body`` with ``mass = part.mass`` and ``moment = part.inertia`` set
explicitly (the shapes carry no mass), ``body.position`` = the centroid, ``body.angle`` = theta, and one
convex ``Poly`` per piece of :func:`convex_pieces`, placed relative to the centroid. pymunk's ``Poly``
silently takes the convex hull and its ``autogeometry`` drops holes (docs/notes.md, docs/contact.md), hence the
decomposition, which never splits a boundary edge: a seam on a sliding face makes parts catch.
Static obstacles are static bodies built the same way.

The pair's friction ``mu`` and restitution ``e`` sit on the shapes of the first dynamic part and ``1`` on
every other shape, because pymunk multiplies the two shapes' values. Contacts that do not involve the
first part get ``mu`` and ``e`` through a ``pre_solve`` callback.

Step choice
-----------
See :func:`simulate_contact`. The rule keeps the largest vertex displacement of a step below a small
fraction of the slop near contact and of the clearance while apart, and lands exactly on every profile
breakpoint. pymunk warm-starts each contact with its last impulse times ``h / h_prev``, so the step only
changes gradually while contacts carry impulse.
"""

from __future__ import annotations

import functools
import math
from array import array
from typing import Sequence

import numpy as np
import pymunk
import shapely
from pymunk._chipmunk_cffi import lib as _chipmunk
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.interrupts import deferred_signals
from fieldassembly.physics import polygon_kernels
from fieldassembly.physics.contact.pieces import convex_pieces, thinnest_piece
from fieldassembly.physics.contact.records import ContactRun
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.contact.stepping import run_steps
from fieldassembly.physics.dynamics import STATE_SIZE
from fieldassembly.physics.fields.base import Field
from fieldassembly.validators import nonnegative, number, positive

_shapes_collide = _chipmunk.cpShapesCollide


@functools.lru_cache(maxsize=256)
def _centroid_pieces(part: Part) -> tuple[list[tuple[float, float]], ...]:
    """The part's convex pieces as pymunk vertex lists about its centroid (once per part, not once per run)."""
    c = part.centroid
    return tuple([(float(x - c[0]), float(y - c[1])) for x, y in piece] for piece in convex_pieces(part))

__all__ = ["simulate_contact"]


# ----------------------------------------------------------------------------------------------
# The engine
# ----------------------------------------------------------------------------------------------


def _check_inputs(parts, fld, state0, damping, t_start, t_end, static_parts, separation_margin, settle_speed):
    parts = tuple(parts)
    if not parts:
        raise InvalidFieldError("simulate_contact.parts: expected at least one dynamic Part, got none")
    for i, p in enumerate(parts):
        if not isinstance(p, Part):
            raise InvalidGeometryError(f"simulate_contact.parts[{i}]: expected a Part, got {type(p).__name__}")
    if not isinstance(fld, Field):
        raise InvalidFieldError(f"simulate_contact.field: expected a Field, got {type(fld).__name__}")
    statics = []
    for i, item in enumerate(static_parts):
        try:
            part, pose = item
        except (TypeError, ValueError):
            raise InvalidFieldError(
                f"simulate_contact.static_parts[{i}]: expected a (Part, Pose) pair, got {item!r}") from None
        if not isinstance(part, Part):
            raise InvalidGeometryError(
                f"simulate_contact.static_parts[{i}]: expected a Part, got {type(part).__name__}")
        statics.append((part, Pose.coerce(pose)))
    try:
        y0 = np.array(state0, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidFieldError(f"simulate_contact.state0: expected {STATE_SIZE * len(parts)} numbers") from None
    if y0.shape != (STATE_SIZE * len(parts),):
        raise InvalidFieldError(
            f"simulate_contact.state0: expected {STATE_SIZE * len(parts)} numbers "
            f"(x, y, theta, vx, vy, omega per part), got {y0.size}")
    if not np.all(np.isfinite(y0)):
        raise InvalidFieldError(f"simulate_contact.state0: expected finite numbers, got {y0.tolist()}")

    k = nonnegative(damping, "simulate_contact.damping", InvalidFieldError)
    t0 = number(t_start, "simulate_contact.t_start", InvalidFieldError)
    t1 = number(t_end, "simulate_contact.t_end", InvalidFieldError)
    if not t1 > t0:
        raise InvalidFieldError(f"simulate_contact.t_end: expected a time after t_start = {t0}, got {t_end!r}")
    margin = None if separation_margin is None else positive(separation_margin, "simulate_contact.separation_margin",
                                                                 InvalidFieldError)
    settle = None if settle_speed is None else positive(settle_speed, "simulate_contact.settle_speed",
                                                        InvalidFieldError)
    return parts, tuple(statics), y0, k, t0, t1, margin, settle


class _Engine:
    """One pymunk space for one run; never copied or pickled (docs/contact.md: the contact cache would be lost)."""

    def __init__(self, parts: tuple[Part, ...], statics: tuple[tuple[Part, Pose], ...], damping: float,
                 settings: ContactSettings):
        self.parts = parts
        self.statics = statics
        self.settings = settings
        self.count = len(parts)
        self.size = min(p.radius for p in parts)
        self.slop = settings.slop_fraction * self.size
        self.thinnest = min(thinnest_piece(p) for p in (*parts, *(s for s, _ in statics)))
        self.mass = [p.mass for p in parts]
        self.inertia = [p.inertia for p in parts]
        self.radius = [p.radius for p in parts]
        self.decay = [damping / p.density for p in parts]
        self.centroid = [tuple(float(c) for c in p.centroid) for p in parts]
        self.space = space = pymunk.Space()
        space.collision_slop = self.slop
        space.iterations = settings.iterations
        space.damping = 1.0
        space.gravity = (0.0, 0.0)
        self.bodies: list[pymunk.Body] = []
        self.owner: dict[pymunk.Shape, int] = {}
        mu, e = settings.friction, settings.restitution
        for i, part in enumerate(parts):
            body = pymunk.Body(part.mass, part.inertia, body_type=pymunk.Body.DYNAMIC)
            shapes = self._shapes(body, part, first=(i == 0), mu=mu, e=e)
            space.add(body, *shapes)
            self.bodies.append(body)
            for s in shapes:
                self.owner[s] = i
        for j, (part, pose) in enumerate(statics):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            body.position = tuple(float(c) for c in part.centroid_world(pose))
            body.angle = pose.theta
            shapes = self._shapes(body, part, first=False, mu=mu, e=e)
            space.add(body, *shapes)
            for s in shapes:
                self.owner[s] = self.count + j
        self.contacts = array("d")
        self.step_index = 0
        self.step_impulse = 0.0
        self.damping = damping
        if self.count >= 2 and (self.count >= 3 or statics):
            def pair_values(arbiter, space_, data):
                # pairs without the first part: both shapes carry 1, so set the pair's values here
                arbiter.friction = mu
                arbiter.restitution = e
            space.on_collision(2, 2, pre_solve=pair_values)
        space.on_collision(None, None, post_solve=self._record)
        self._world_local = [
            (p.vertices_local - p.centroid, [h - p.centroid for h in p.holes_local]) for p in parts]
        self._static_geoms = [part.polygon_world(pose) for part, pose in statics]
        self._pair_distances = None
        for g in self._static_geoms:
            shapely.prepare(g)
        self._dynamic_shapes = [sh for sh in self.owner if self.owner[sh] < self.count]
        # each dynamic piece with every piece of another part (each pair once, the dynamic piece first)
        self._cross_pairs = [(a, b) for a in self._dynamic_shapes for b in self.owner
                             if self.owner[b] != self.owner[a] and not (b in self._dynamic_shapes
                                                                      and self.owner[b] < self.owner[a])]

    def overlap_depth(self) -> float:
        """The deepest geometric overlap of two parts (or a part and an obstacle) at the bodies' current poses.

        Chipmunk's own collision of the convex pieces (``Shape.shapes_collide`` on every pair of pieces of two
        different parts whose bounding boxes meet, the collision ``Space.shape_query`` runs: its contact points'
        distances, negative where they overlap), on the poses after a step and its position correction: the depth
        the judge reads (issue 20, point 4; pymunk's contact points report the overlap found before the step's
        solve). The pieces of one part, which share edges, are never paired.
        """
        for body in self.bodies:
            self.space.reindex_shapes_for_body(body)
        deepest = 0.0
        for shape, other in self._cross_pairs:
            if shape.bb.intersects(other.bb):
                # Chipmunk's cpShapesCollide itself: pymunk's Shape.shapes_collide asserts on a pair that does not
                # touch (pymunk 7.4: "count in (1, 2)"), which bounding boxes that meet can be
                found = _shapes_collide(shape._shape, other._shape)
                for k in range(found.count):
                    deepest = max(deepest, -found.points[k].distance)
        return deepest

    @staticmethod
    def _shapes(body, part: Part, first: bool, mu: float, e: float) -> list[pymunk.Poly]:
        out = []
        for piece in _centroid_pieces(part):
            shape = pymunk.Poly(body, piece)
            # pymunk multiplies the two shapes' values (docs/contact.md): mu and e on one side, 1 on the other
            shape.friction = mu if first else 1.0
            shape.elasticity = e if first else 1.0
            shape.collision_type = 1 if first else 2
            out.append(shape)
        return out

    def _record(self, arbiter, space, data) -> None:
        shape_a, shape_b = arbiter.shapes
        point_set = arbiter.contact_point_set
        n = point_set.normal
        # per-point accumulated normal impulse; pymunk 7 exposes only the arbiter's total
        # (tests/test_contact.py checks their sum against the impulse a resting contact must carry)
        raw = arbiter._arbiter.contacts
        ia, ib = self.owner[shape_a], self.owner[shape_b]
        nx, ny = n.x, n.y
        if ia > ib:
            # report the lower part index first; pymunk's normal points from its shape a to its shape b
            ia, ib, nx, ny = ib, ia, -nx, -ny
        step = self.step_index
        extend = self.contacts.extend
        for k, p in enumerate(point_set.points):
            a, b = p.point_a, p.point_b
            jn = raw[k].jnAcc
            self.step_impulse += jn
            extend((step, 0.5 * (a.x + b.x), 0.5 * (a.y + b.y), nx, ny, jn, -p.distance, ia, ib))

    def gap(self, xs, ys, ths) -> float:
        """Smallest distance between a dynamic part and any other part, exact for polygons: the compiled polygon
        distance between two dynamic parts (:func:`~fieldassembly.physics.polygon_kernels.distance_function`, the one
        the hand-over uses), shapely's to an obstacle."""
        if self._pair_distances is None:
            self._pair_distances = {
                (i, j): polygon_kernels.distance_function([self._world_local[i][0], *self._world_local[i][1]],
                                                          [self._world_local[j][0], *self._world_local[j][1]])
                for i in range(self.count) for j in range(i + 1, self.count)}
        best = math.inf
        for (i, j), distance in self._pair_distances.items():
            best = min(best, distance((xs[i], ys[i], ths[i]), (xs[j], ys[j], ths[j])))
        for i in range(self.count if self._static_geoms else 0):
            c, s = math.cos(ths[i]), math.sin(ths[i])
            rot = np.array([[c, s], [-s, c]])
            shell, holes = self._world_local[i]
            off = np.array([xs[i], ys[i]])
            geom = Polygon(shell @ rot + off, [h @ rot + off for h in holes])
            for g in self._static_geoms:
                best = min(best, g.distance(geom))
        return best


def simulate_contact(parts: Sequence[Part], field: Field, state0, damping: float, t_start: float, t_end: float,
                     settings: ContactSettings | None = None, separation_margin: float | None = None,
                     settle_speed: float | None = None,
                     static_parts: Sequence[tuple[Part, Pose]] = (), settled=None,
                     seat_drift: float | None = None) -> ContactRun:
    """Simulate parts under a field with contact between them and with fixed obstacles.

    Parameters
    ----------
    parts : sequence of Part
        The dynamic parts (P >= 1), for example ``(P1, P2)``.
    field : Field
        The world field; its profiles read the run's clock.
    state0 : (6 P,) array_like
        Initial ``(x, y, theta, vx, vy, omega)`` of each part's centroid, stacked.
    damping : float
        Viscous damping per unit area k, >= 0 (eqs. 3–5). Each part decays at its own rate k / rho.
    t_start, t_end : float
        The run covers ``[t_start, t_end]`` on the profiles' clock (``t_end > t_start``).
    settings : ContactSettings, optional
    separation_margin : float, optional
        If given (> 0, length): stop with status ``"separated"`` once no contact is active and every
        dynamic part is farther than this from every other part. The distance is exact (``_Engine.gap``),
        measured only when a bound on the travel since the last measurement cannot decide. A run that starts out of
        contact and farther apart than the margin stops at once.
    settle_speed : float, optional
        If given (> 0, length per time): stop with status ``"settled"`` once the field's resultant on every
        part is exactly zero (its profiles have ended, or it vanishes at the current poses) and every part's
        centroid speed and ``|omega| × radius`` are below it.
    static_parts : sequence of (Part, Pose)
        Fixed obstacles (walls, a slot block), each placed by its frame pose.
    settled : callable, optional
        ``settled(t, state) -> bool``, asked after every step once the field's resultant on every part is
        exactly zero: True stops the run with status ``"settled"``. The hybrid engine uses it to stop as
        soon as what is left of the motion is a free decay it can finish in closed form.
    seat_drift : float, optional
        If given (> 0, length): a pair at rest on each other under a field constant in time ends the run as one
        body in closed form (status ``"seated"``, :mod:`~fieldassembly.physics.contact.seated`) if its checks hold.

    Returns
    -------
    ContactRun

    Raises
    ------
    SimulationError
        For bad arguments; when ``settings.max_steps`` steps do not reach the end; when a step floor would
        let a vertex travel more than a quarter of the thinnest convex piece in one step (tunnelling).
    InvalidGeometryError
        For something other than a Part.

    Notes
    -----
    **Automatic step.** Let ``v_i = |v| + |omega| r`` be the largest vertex speed of part i (r its
    radius) and ``A_i = |F|/M + |T| r / I_z`` the largest vertex acceleration the field gives it (from the
    previous step's resultant). A step moves a vertex by at most ``v_i h + A_i h²/2``, and the rule keeps
    that below the allowed displacement

    ``delta = min(max(0.5 × slop, 0.25 × gap), 0.05 × w)``,

    where ``gap`` is a lower bound on the current distance between the parts (0 while in contact; it
    shrinks by the travel bound each step and is re-measured when half of it may be used up) and ``w`` the
    smallest width of any convex piece. So ``h = 2 delta / (v + sqrt(v² + 2 A delta))``, the smallest over
    the parts. Near contact the per-step travel stays below half the slop,
    so an impact never overlaps by more than that before the solver acts; far apart, a quarter of the gap
    (the gap closes geometrically, so the slowdown costs only a few steps). The step is then clamped to
    a ceiling ``min(0.05/a_max, 0.01 × length of the current profile segment)`` (``a = k/rho``; segments are
    the intervals between the field's breakpoints) and a floor of 1e-4 of the ceiling; the rule and the
    ceiling are both multiplied by ``settings.step_scale``, so 0.5 halves every step. It grows by at most
    a factor 2 per step. pymunk warm-starts each contact with its last impulse ``J`` times ``h / h_prev``,
    so growing the step by ``g`` pushes the parts apart with an extra ``(g - 1) J``; while contacts carry
    an impulse, ``g - 1`` is held to a quarter of the field's impulse over a step divided by ``J`` (no
    growth during an impact, or with the field off). It lands exactly on every
    breakpoint and on ``t_end``. If the floor lets a vertex move more than a quarter of ``w`` in one step,
    the run raises rather than risk tunnelling (docs/contact.md).

    A step of ``ContactSettings.step`` replaces the rule (landing on breakpoints still applies).

    Examples
    --------
    >>> from fieldassembly.physics.fields import Push
    >>> sq = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> run = simulate_contact([sq], Push(0.0), [0.5, 0.5, 0, 0.2, 0, 0], damping=0.0, t_start=0, t_end=1)
    >>> round(float(run.final_state[0]), 12)   # free flight at 0.2 for 1 time unit
    0.7
    """
    settings = settings or ContactSettings()
    if not isinstance(settings, ContactSettings):
        raise InvalidFieldError(f"simulate_contact.settings: expected ContactSettings, got {type(settings).__name__}")
    parts, statics, y0, k, t0, t1, margin, settle = _check_inputs(
        parts, field, state0, damping, t_start, t_end, static_parts, separation_margin, settle_speed)
    if settled is not None and not callable(settled):
        raise InvalidFieldError(f"simulate_contact.settled: expected a callable settled(t, state), got "
                                f"{type(settled).__name__}")
    seat_drift = None if seat_drift is None else positive(seat_drift, "simulate_contact.seat_drift", InvalidFieldError)
    engine = _Engine(parts, statics, k, settings)
    # pymunk calls _record and pair_values through cffi, which swallows an exception raised there:
    # signals are recorded during the run and acted on between two steps (fieldassembly.interrupts)
    with deferred_signals() as latch:
        return run_steps(engine, field, y0, t0, t1, margin, settle, settled, latch, seat_drift)
