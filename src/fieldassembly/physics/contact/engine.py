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
   much impulse, a relative error of about ``h`` in the push distance of eq. (17).
2. **Exact per-area damping** (NOTES.md, "Model": ``F_d = -k S v``, ``T_d = -k omega I_z / rho``). Both
   rates decay as ``exp(-a t)`` with ``a = k / rho``, the part's own rate. A force ``F`` held over the step
   gives the exact velocity ``v' = v e^{-a h} + (F/M) h (1 - e^{-a h})/(a h)`` (CONTACT.md, "Exact damping
   inside a step"), and likewise ``omega'`` with ``T / I_z``. The engine computes ``v'`` itself and hands
   pymunk the force ``M (v' - v) / h`` with ``space.damping = 1``: pymunk's built-in velocity update
   ``v + (f / M) h`` then lands exactly on ``v'`` and zeroes ``body.force`` and ``body.torque`` after the
   step, so nothing accumulates (CONTACT.md, "pymunk pitfalls"). This is the per-body damping of a
   Python ``velocity_func`` without a Python call inside ``Space.step``.
3. **Positions.** ``Space.step`` moves the positions first, with the velocity from the end of the
   previous step (CONTACT.md): ``x + h v``, a first-order rule whose error CONTACT.md measured at 5.4e-3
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
   than it came in (:func:`_keep_contacts_passive`).
5. **Contacts** are read in a ``post_solve`` callback: for each contact point its world position, normal,
   accumulated normal impulse and penetration depth. pymunk 7 exposes only an arbiter's total impulse;
   the per-point values are read from its contact records (``arbiter._arbiter.contacts[k].jnAcc``, the
   fields pymunk's own pickling reads), which is why the dependency is pinned below pymunk 8.

Bodies
------
Each part becomes one dynamic pymunk ``Body`` with ``mass = part.mass`` and ``moment = part.inertia`` set
explicitly (the shapes carry no mass), ``body.position`` = the centroid, ``body.angle`` = theta, and one
convex ``Poly`` per piece of :func:`convex_pieces`, placed relative to the centroid. pymunk's ``Poly``
silently takes the convex hull and its ``autogeometry`` drops holes (NOTES.md, CONTACT.md), hence the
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

import math
from array import array
from typing import Sequence

import numpy as np
import pymunk
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError, SimulationError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.interrupts import SignalLatch, deferred_signals
from fieldassembly.physics.contact.pieces import _min_width, convex_pieces
from fieldassembly.physics.contact.records import _CONTACT_COLUMNS, ContactPoint, ContactRun, _contact_points
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import STATE_SIZE
from fieldassembly.physics.fields.base import Field, FieldSum, resultant_floats
from fieldassembly.physics.fields.profiles import Profile
from fieldassembly.validators import nonnegative, number, positive

__all__ = ["simulate_contact"]


# Step rule (see simulate_contact): fractions of the largest per-step vertex displacement.
_SLOP_FRACTION_PER_STEP = 0.5      # near contact: half the collision slop
_GAP_FRACTION_PER_STEP = 0.25      # apart: a quarter of the lower bound on the gap
_WIDTH_FRACTION_PER_STEP = 0.05    # never more than 5% of the thinnest convex piece
_TUNNEL_FRACTION = 0.25            # a step floor that moves a vertex farther than this is refused
_CEILING_FRACTION = 0.05           # h <= 5% of the damping time
_SEGMENT_FRACTION = 0.01           # h <= 1% of the profile segment (the field's own time scale)
_FLOOR_FRACTION = 1e-4             # h >= 1e-4 of the ceiling
_GROWTH_FREE = 2.0                 # step growth per step while no contact carries an impulse
_GROWTH_IMPULSE_SHARE = 0.25       # in contact, growth may inject at most this share of a step's push
_REMEASURE_SLOPS = 8.0             # re-measure the gap after this many slops of travel at most
_SEPARATION_STRIDE = 0.05          # near the separation margin, re-measure after 5% of it of travel
_LANDING_STEPS = 8                 # reach a breakpoint in up to 8 equal steps


# ----------------------------------------------------------------------------------------------
# The engine
# ----------------------------------------------------------------------------------------------


def _field_end(fld: Field) -> float:
    """A time after which the field is zero everywhere, from its profiles' supports (``inf`` if unknown).

    A :class:`~fieldassembly.physics.fields.Profile` is zero outside its ``support``; a field made of a spatial
    law times a profile is therefore zero after the support ends, whatever the pose.
    """
    if isinstance(fld, FieldSum):
        return max((_field_end(f) for f in fld.fields), default=-math.inf)
    profile = getattr(fld, "profile", None)
    if isinstance(profile, Profile):
        return float(profile.support[1])
    return math.inf


def _decay_factors(x: float) -> tuple[float, float, float]:
    """``e^{-x}``, ``phi1 = (1 - e^{-x})/x`` and ``phi2 = (x - 1 + e^{-x})/x²`` for ``x = a h >= 0``.

    Over a step ``h`` with a held acceleration ``A`` and decay rate ``a`` (NOTES.md, "Model"), the exact
    motion is ``v' = v e^{-x} + A h phi1`` and ``x' = x + h (v phi1 + A h phi2)``.
    """
    if x < 1e-3:
        # series: the closed forms cancel badly for small x
        phi1 = 1.0 - x / 2.0 + x * x / 6.0 - x ** 3 / 24.0 + x ** 4 / 120.0
        phi2 = 0.5 - x / 6.0 + x * x / 24.0 - x ** 3 / 120.0 + x ** 4 / 720.0
        return math.exp(-x), phi1, phi2
    em1 = math.expm1(-x)
    return em1 + 1.0, -em1 / x, (x + em1) / (x * x)


def _keep_contacts_passive(velocities, free, mass, inertia, bodies) -> None:
    """Scale down a step's contact velocity change if it would add kinetic energy.

    Contacts with e <= 1 are passive, but pymunk's sequential-impulse solver, with friction, can return
    a flat face impact at e = 1 with about 4e-4 more speed than it came in with. With ``u_free`` the
    velocities the solver started from (after the field and damping) and ``du`` its change, the kinetic
    energy is ``K(l) = K_free + l b + l² c`` along ``u_free + l du``; if ``K(1) > K_free`` and ``b < 0``,
    ``l = -b / c`` brings it back to ``K_free`` exactly. Nothing changes otherwise.
    """
    b = c = 0.0
    for i in range(len(bodies)):
        vx_free, vy_free, w_free = free[i][:3]
        dvx, dvy, dw = velocities[i][0] - vx_free, velocities[i][1] - vy_free, velocities[i][2] - w_free
        b += mass[i] * (vx_free * dvx + vy_free * dvy) + inertia[i] * w_free * dw
        c += 0.5 * (mass[i] * (dvx * dvx + dvy * dvy) + inertia[i] * dw * dw)
    if b + c <= 0.0 or b >= 0.0:
        return
    scale = -b / c
    for i, body in enumerate(bodies):
        vx_free, vy_free, w_free = free[i][:3]
        v = velocities[i]
        v[0] = vx_free + scale * (v[0] - vx_free)
        v[1] = vy_free + scale * (v[1] - vy_free)
        v[2] = w_free + scale * (v[2] - w_free)
        body.velocity = (v[0], v[1])
        body.angular_velocity = v[2]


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
    """One pymunk space for one run; never copied or pickled (CONTACT.md: the contact cache would be lost)."""

    def __init__(self, parts: tuple[Part, ...], statics: tuple[tuple[Part, Pose], ...], damping: float,
                 settings: ContactSettings):
        self.parts = parts
        self.statics = statics
        self.settings = settings
        self.count = len(parts)
        self.size = min(p.radius for p in parts)
        self.slop = settings.slop_fraction * self.size
        widths = [_min_width(piece) for p in (*parts, *(s for s, _ in statics)) for piece in convex_pieces(p)]
        self.thinnest = min(widths)
        self.mass = [p.mass for p in parts]
        self.inertia = [p.inertia for p in parts]
        self.radius = [p.radius for p in parts]
        self.decay = [damping / p.density for p in parts]
        self.centroid = [tuple(float(c) for c in p.centroid) for p in parts]
        self.space = space = pymunk.Space()
        space.collision_slop = self.slop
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
        for g in self._static_geoms:
            shapely.prepare(g)

    @staticmethod
    def _shapes(body, part: Part, first: bool, mu: float, e: float) -> list[pymunk.Poly]:
        c = part.centroid
        out = []
        for piece in convex_pieces(part):
            shape = pymunk.Poly(body, [(float(x - c[0]), float(y - c[1])) for x, y in piece])
            # pymunk multiplies the two shapes' values (CONTACT.md): mu and e on one side, 1 on the other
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
        """Smallest distance between a dynamic part and any other part (shapely, exact for polygons)."""
        geoms = []
        for i in range(self.count):
            c, s = math.cos(ths[i]), math.sin(ths[i])
            rot = np.array([[c, s], [-s, c]])
            shell, holes = self._world_local[i]
            off = np.array([xs[i], ys[i]])
            geoms.append(Polygon(shell @ rot + off, [h @ rot + off for h in holes]))
        best = math.inf
        for i in range(self.count):
            for j in range(i + 1, self.count):
                best = min(best, geoms[i].distance(geoms[j]))
            for g in self._static_geoms:
                best = min(best, g.distance(geoms[i]))
        return best


def simulate_contact(parts: Sequence[Part], field: Field, state0, damping: float, t_start: float, t_end: float,
                     settings: ContactSettings | None = None, separation_margin: float | None = None,
                     settle_speed: float | None = None,
                     static_parts: Sequence[tuple[Part, Pose]] = (), settled=None) -> ContactRun:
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
        dynamic part is farther than this from every other part. The distance is shapely's, measured only
        when a bound on the travel since the last measurement cannot decide. A run that starts out of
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
    the run raises rather than risk tunnelling (CONTACT.md).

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
    engine = _Engine(parts, statics, k, settings)
    # pymunk calls _record and pair_values through cffi, which swallows an exception raised there:
    # signals are recorded during the run and acted on between two steps (fieldassembly.interrupts)
    with deferred_signals() as latch:
        return _run(engine, field, y0, t0, t1, margin, settle, settled, latch)


def _run(engine: _Engine, fld: Field, y0: np.ndarray, t0: float, t1: float, margin: float | None,
         settle: float | None, settled, latch: SignalLatch) -> ContactRun:
    settings = engine.settings
    count = engine.count
    bodies = engine.bodies
    space = engine.space
    mass, inertia, radius, decay, centroid = engine.mass, engine.inertia, engine.radius, engine.decay, engine.centroid
    slop = engine.slop
    width = engine.thinnest
    field_end = _field_end(fld)
    stops = sorted({b for b in fld.breakpoints() if t0 < b < t1} | {t1})
    segment_starts = [t0] + stops[:-1]
    a_max = max(decay)
    damping_time = 1.0 / a_max if a_max > 0 else math.inf
    fixed = settings.step
    step_scale = settings.step_scale
    max_steps = settings.max_steps
    sqrt, hypot, cos, sin = math.sqrt, math.hypot, math.cos, math.sin

    xs = [float(y0[STATE_SIZE * i + 0]) for i in range(count)]
    ys = [float(y0[STATE_SIZE * i + 1]) for i in range(count)]
    ths = [float(y0[STATE_SIZE * i + 2]) for i in range(count)]
    vxs = [float(y0[STATE_SIZE * i + 3]) for i in range(count)]
    vys = [float(y0[STATE_SIZE * i + 4]) for i in range(count)]
    ws = [float(y0[STATE_SIZE * i + 5]) for i in range(count)]
    for i, body in enumerate(bodies):
        body.position = (xs[i], ys[i])
        body.angle = ths[i]
        body.velocity = (vxs[i], vys[i])
        body.angular_velocity = ws[i]

    times = array("d", [t0])
    states = array("d")
    wrench_rows = array("d")
    for i in range(count):
        states.extend((xs[i], ys[i], ths[i], vxs[i], vys[i], ws[i]))

    def wrench_at(t: float, px, py, pth) -> list[float]:
        out = []
        if t > field_end:
            return [0.0] * (3 * count)
        for i, part in enumerate(engine.parts):
            c, s = cos(pth[i]), sin(pth[i])
            cx, cy = centroid[i]
            out.extend(resultant_floats(fld, part, px[i] - (c * cx - s * cy), py[i] - (s * cx + c * cy), pth[i], t))
        return out

    forces = wrench_at(t0, xs, ys, ths)
    gap = engine.gap(xs, ys, ths)
    travelled = 0.0
    in_contact = False
    status = "duration"
    h_prev = 0.0
    t = t0
    stop_index = 0
    n = 0
    contacts = engine.contacts
    count_before = 0
    growth = _GROWTH_FREE
    if margin is not None and gap > margin:
        status = "separated"

    while status != "separated":
        if n >= max_steps:
            raise SimulationError(
                f"simulate_contact: reached ContactSettings.max_steps = {max_steps} at t = {t:.6g}, before "
                f"t_end = {t1:.6g} (last step {h_prev:.3g}); raise max_steps, shorten the run, or stop it earlier "
                "with separation_margin or settle_speed")
        while stops[stop_index] <= t:
            stop_index += 1
        t_stop = stops[stop_index]
        # ---- step choice
        if fixed is not None:
            h = fixed
        else:
            lower = gap - travelled
            delta = min(max(_SLOP_FRACTION_PER_STEP * slop, _GAP_FRACTION_PER_STEP * lower),
                        _WIDTH_FRACTION_PER_STEP * width)
            h = math.inf
            for i in range(count):
                vb = hypot(vxs[i], vys[i]) + abs(ws[i]) * radius[i]
                acc = (hypot(forces[3 * i], forces[3 * i + 1]) / mass[i]
                       + abs(forces[3 * i + 2]) * radius[i] / inertia[i])
                denominator = vb + sqrt(vb * vb + 2.0 * acc * delta)
                if denominator > 0.0:
                    h = min(h, 2.0 * delta / denominator)
            h *= step_scale
            segment = t_stop - segment_starts[stop_index]
            ceiling = step_scale * min(_CEILING_FRACTION * damping_time, _SEGMENT_FRACTION * segment)
            h = min(max(h, _FLOOR_FRACTION * ceiling), ceiling)
            if h_prev > 0.0:
                h = min(h, growth * h_prev)
        remaining = t_stop - t
        if remaining <= h:
            h = remaining
        elif remaining < _LANDING_STEPS * h:
            # reach the stop in equal steps: a sudden short step would upset pymunk's warm start
            h = remaining / math.ceil(remaining / h)
        vmax = max(hypot(vxs[i], vys[i]) + abs(ws[i]) * radius[i] for i in range(count))
        if vmax * h > _TUNNEL_FRACTION * width:
            raise SimulationError(
                f"simulate_contact: at t = {t:.6g} a vertex would move {vmax * h:.3g} in one step of {h:.3g}, more "
                f"than a quarter of the thinnest convex piece ({width:.3g}); the parts are too fast for the "
                "contact engine (tunnelling risk, CONTACT.md)")
        # ---- field resultant at the step midpoint, on the pose extrapolated there
        half = 0.5 * h
        t_mid = t + half
        if t_mid > field_end:
            forces = [0.0] * (3 * count)
        else:
            forces = wrench_at(t_mid, [xs[i] + half * vxs[i] for i in range(count)],
                               [ys[i] + half * vys[i] for i in range(count)],
                               [ths[i] + half * ws[i] for i in range(count)])
        wrench_rows.extend(forces)
        # ---- exact damped motion over the step; the velocity is handed to pymunk as an equivalent force
        free = []
        for i, body in enumerate(bodies):
            d, phi1, phi2 = _decay_factors(decay[i] * h)
            ax, ay, aw = forces[3 * i] / mass[i], forces[3 * i + 1] / mass[i], forces[3 * i + 2] / inertia[i]
            vx_new = vxs[i] * d + ax * h * phi1
            vy_new = vys[i] * d + ay * h * phi1
            w_new = ws[i] * d + aw * h * phi1
            # free-flight displacement minus pymunk's h v: the correction added after the step
            free.append((vx_new, vy_new, w_new,
                         h * (vxs[i] * (phi1 - 1.0) + ax * h * phi2),
                         h * (vys[i] * (phi1 - 1.0) + ay * h * phi2),
                         h * (ws[i] * (phi1 - 1.0) + aw * h * phi2),
                         h * phi2 / phi1))
            body.force = (mass[i] * (vx_new - vxs[i]) / h, mass[i] * (vy_new - vys[i]) / h)
            body.torque = inertia[i] * (w_new - ws[i]) / h
        engine.step_index = n + 1
        engine.step_impulse = 0.0
        space.step(h)
        latch.deliver()
        n += 1
        t = t_stop if h == remaining else t + h
        h_prev = h
        # ---- read back
        velocities = []
        for body in bodies:
            v = body.velocity
            velocities.append([v.x, v.y, body.angular_velocity])
        count_now = len(contacts)
        in_contact = count_now > count_before
        count_before = count_now
        if in_contact:
            _keep_contacts_passive(velocities, free, mass, inertia, bodies)
        # ---- correct the positions: exact free flight, plus the contact impulses' velocity change du
        # spread over the step like a held force (h phi2/phi1 du, about h/2 du: the trapezoidal rule; in
        # resting contact it cancels the push's displacement exactly); record
        step_travel = 0.0
        for i, body in enumerate(bodies):
            p = body.position
            th = body.angle
            vx, vy, w = velocities[i]
            vx_free, vy_free, w_free, cx, cy, cth, lag = free[i]
            dx = cx + lag * (vx - vx_free)
            dy = cy + lag * (vy - vy_free)
            dth = cth + lag * (w - w_free)
            step_travel += h * (hypot(vxs[i], vys[i]) + abs(ws[i]) * radius[i]) + hypot(dx, dy) + abs(dth) * radius[i]
            x, y, th = p.x + dx, p.y + dy, th + dth
            if dx != 0.0 or dy != 0.0:
                body.position = (x, y)
            if dth != 0.0:
                body.angle = th
            xs[i], ys[i], ths[i], vxs[i], vys[i], ws[i] = x, y, th, vx, vy, w
            states.extend((x, y, th, vx, vy, w))
        times.append(t)
        # pymunk warm-starts a contact with its last impulse J times h / h_prev, so growing the step by g
        # pushes the parts apart with an extra (g - 1) J: allow at most a quarter of the field's impulse
        # over one step (none during an impact, or with the field off)
        impulse = engine.step_impulse
        if impulse > 0.0:
            push = h * sum(hypot(forces[3 * i], forces[3 * i + 1]) for i in range(count))
            growth = 1.0 + min(_GROWTH_FREE - 1.0, _GROWTH_IMPULSE_SHARE * push / impulse)
        else:
            growth = _GROWTH_FREE
        # ---- gap bookkeeping
        if in_contact:
            gap, travelled = 0.0, 0.0
        else:
            travelled += step_travel
            if (travelled >= max(0.5 * gap, _REMEASURE_SLOPS * slop)
                    or (margin is not None and gap + travelled > margin
                        and travelled >= max(_SEPARATION_STRIDE * margin, _REMEASURE_SLOPS * slop))):
                gap, travelled = engine.gap(xs, ys, ths), 0.0
            if margin is not None and gap - travelled > margin:
                status = "separated"
                break
        # ---- settled?
        if settle is not None and all(
                hypot(vxs[i], vys[i]) < settle and abs(ws[i]) * radius[i] < settle for i in range(count)):
            if t > field_end or (not any(forces) and not any(wrench_at(t, xs, ys, ths))):
                status = "settled"
                break
        if settled is not None and t < t1 and (t > field_end or (not any(forces) and not any(wrench_at(t, xs, ys, ths)))):
            if settled(t, np.frombuffer(states, dtype=float)[-STATE_SIZE * count:]):
                status = "settled"
                break
        if t >= t1:
            break

    wrench_rows.extend(wrench_at(t, xs, ys, ths))
    times_arr = np.frombuffer(times, dtype=float).copy()
    states_arr = np.frombuffer(states, dtype=float).reshape(len(times_arr), STATE_SIZE * count).copy()
    wrench_arr = np.frombuffer(wrench_rows, dtype=float).reshape(len(times_arr), 3 * count).copy()
    table = np.frombuffer(contacts, dtype=float).reshape(-1, _CONTACT_COLUMNS).copy()
    first = None
    max_depth = 0.0
    final: tuple[ContactPoint, ...] = ()
    if len(table):
        first = float(times_arr[int(table[0, 0])])
        max_depth = max(0.0, float(table[:, 6].max()))
        last_step = len(times_arr) - 1
        final = _contact_points(table[table[:, 0] == last_step], times_arr)
    for arr in (times_arr, states_arr, wrench_arr, table):
        arr.setflags(write=False)
    return ContactRun(
        parts=engine.parts, static_parts=engine.statics, times=times_arr, states=states_arr, wrenches=wrench_arr,
        first_contact_time=first, max_penetration=max_depth, status=status, final_contact=final,
        damping=engine.damping, slop=slop, settings=settings, contact_table=table)
