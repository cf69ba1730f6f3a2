"""The contact engine's time stepping: step choice, the exact field and damping, the passive clamp, the positions.

Conventions: ``docs/conventions.md``. How a step is taken, and why, is in the docstring of
:mod:`fieldassembly.physics.contact.engine`; the step rule is in the Notes of
:func:`~fieldassembly.physics.contact.engine.simulate_contact`. :func:`run_steps` drives one pymunk space
(the engine's ``_Engine``) from ``t0`` to ``t1`` and returns the :class:`ContactRun`.
"""

from __future__ import annotations

import math
from array import array

import numpy as np

from fieldassembly.errors import SimulationError
from fieldassembly.interrupts import SignalLatch
from fieldassembly.physics.contact.records import _CONTACT_COLUMNS, ContactPoint, ContactRun, _contact_points
from fieldassembly.physics.contact.seated import SEAT_STEPS, SeatedTail, seated_tail
from fieldassembly.physics.dynamics import STATE_SIZE
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.compiled import fast_resultant
from fieldassembly.physics.fields.profiles import Profile

__all__ = ["run_steps"]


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
# Pieces of a step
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


def _field_constant(fld: Field, t0: float, t1: float) -> bool:
    """Whether the field is constant in time on ``[t0, t1]``, from its profiles (False where one is unknown)."""
    if isinstance(fld, FieldSum):
        return all(_field_constant(f, t0, t1) for f in fld.fields)
    profile = getattr(fld, "profile", None)
    return isinstance(profile, Profile) and profile.constant_on(t0, t1)


def _decay_factors(x: float) -> tuple[float, float, float]:
    """``e^{-x}``, ``phi1 = (1 - e^{-x})/x`` and ``phi2 = (x - 1 + e^{-x})/x²`` for ``x = a h >= 0``.

    Over a step ``h`` with a held acceleration ``A`` and decay rate ``a`` (docs/notes.md, "Model"), the exact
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
    velocities the solver started from (after the field and damping: the field's work over the step) and
    ``du`` its change, the kinetic energy is ``K(l) = K_free + l b + l² c`` along ``u_free + l du``. If
    ``K(1) > K_free``: where ``b < 0``, ``l = -b / c`` brings it back to ``K_free`` exactly, changing only
    the contact's part; where ``b >= 0`` no share of ``du`` keeps the energy, and the velocities after the
    step are scaled by ``sqrt(K_free / K(1))`` (a change of the order of the gain, about 1e-6 relative,
    which keeps each contact's normal velocity non-negative). Nothing changes otherwise.
    """
    b = c = k_free = 0.0
    for i in range(len(bodies)):
        vx_free, vy_free, w_free = free[i][:3]
        dvx, dvy, dw = velocities[i][0] - vx_free, velocities[i][1] - vy_free, velocities[i][2] - w_free
        b += mass[i] * (vx_free * dvx + vy_free * dvy) + inertia[i] * w_free * dw
        c += 0.5 * (mass[i] * (dvx * dvx + dvy * dvy) + inertia[i] * dw * dw)
        k_free += 0.5 * (mass[i] * (vx_free * vx_free + vy_free * vy_free) + inertia[i] * w_free * w_free)
    if b + c <= 0.0:
        return
    if b < 0.0:
        scale = -b / c
        for i in range(len(bodies)):
            vx_free, vy_free, w_free = free[i][:3]
            v = velocities[i]
            v[0] = vx_free + scale * (v[0] - vx_free)
            v[1] = vy_free + scale * (v[1] - vy_free)
            v[2] = w_free + scale * (v[2] - w_free)
    else:
        shrink = math.sqrt(k_free / (k_free + b + c))
        for v in velocities:
            v[0], v[1], v[2] = shrink * v[0], shrink * v[1], shrink * v[2]
    for v, body in zip(velocities, bodies):
        body.velocity = (v[0], v[1])
        body.angular_velocity = v[2]


# ----------------------------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------------------------


class _Stepper:
    """The mutable state of one run: the parts' states, the clock, the step rule's memory, the records."""

    def __init__(self, engine, fld: Field, y0: np.ndarray, t0: float, t1: float, margin: float | None):
        self.engine, self.fld, self.margin = engine, fld, margin
        self.resultant = fast_resultant(fld)
        self.settings = engine.settings
        self.count = count = engine.count
        self.field_end = _field_end(fld)
        self.stops = sorted({b for b in fld.breakpoints() if t0 < b < t1} | {t1})
        self.segment_starts = [t0] + self.stops[:-1]
        a_max = max(engine.decay)
        self.damping_time = 1.0 / a_max if a_max > 0 else math.inf
        self.t0, self.t1 = t0, t1
        self.xs = [float(y0[STATE_SIZE * i + 0]) for i in range(count)]
        self.ys = [float(y0[STATE_SIZE * i + 1]) for i in range(count)]
        self.ths = [float(y0[STATE_SIZE * i + 2]) for i in range(count)]
        self.vxs = [float(y0[STATE_SIZE * i + 3]) for i in range(count)]
        self.vys = [float(y0[STATE_SIZE * i + 4]) for i in range(count)]
        self.ws = [float(y0[STATE_SIZE * i + 5]) for i in range(count)]
        for i, body in enumerate(engine.bodies):
            body.position = (self.xs[i], self.ys[i])
            body.angle = self.ths[i]
            body.velocity = (self.vxs[i], self.vys[i])
            body.angular_velocity = self.ws[i]
        self.times = array("d", [t0])
        self.states = array("d")
        self.wrench_rows = array("d")
        for i in range(count):
            self.states.extend((self.xs[i], self.ys[i], self.ths[i], self.vxs[i], self.vys[i], self.ws[i]))
        self.forces = self.wrench_at(t0, self.xs, self.ys, self.ths)
        self.gap = engine.gap(self.xs, self.ys, self.ths)
        self.travelled = 0.0
        self.h_prev = 0.0
        self.t = t0
        self.stop_index = 0
        self.n = 0
        self.count_before = 0
        self.step_rows = (0, 0)
        self.growth = _GROWTH_FREE
        self.seated_steps = 0
        self.deepest = 0.0
        self.seat_wait = 0
        self.seat_backoff = SEAT_STEPS

    def wrench_at(self, t: float, px, py, pth) -> list[float]:
        """The field's exact ``(Fx, Fy, T)`` on every part at these centroid states, stacked."""
        if t > self.field_end:
            return [0.0] * (3 * self.count)
        out = []
        cos, sin = math.cos, math.sin
        for i, part in enumerate(self.engine.parts):
            c, s = cos(pth[i]), sin(pth[i])
            cx, cy = self.engine.centroid[i]
            out.extend(self.resultant(part, px[i] - (c * cx - s * cy), py[i] - (s * cx + c * cy), pth[i], t))
        return out

    def field_is_off(self, t: float) -> bool:
        return t > self.field_end or (not any(self.forces) and not any(self.wrench_at(t, self.xs, self.ys, self.ths)))

    def choose_step(self) -> tuple[float, float, float]:
        """``(h, remaining, t_stop)``: the step (simulate_contact's Notes), landing on the next breakpoint."""
        engine, settings = self.engine, self.settings
        hypot, sqrt = math.hypot, math.sqrt
        while self.stops[self.stop_index] <= self.t:
            self.stop_index += 1
        t_stop = self.stops[self.stop_index]
        if settings.step is not None:
            h = settings.step
        else:
            lower = self.gap - self.travelled
            delta = min(max(_SLOP_FRACTION_PER_STEP * engine.slop, _GAP_FRACTION_PER_STEP * lower),
                        _WIDTH_FRACTION_PER_STEP * engine.thinnest)
            h = math.inf
            forces, mass, inertia, radius = self.forces, engine.mass, engine.inertia, engine.radius
            for i in range(self.count):
                vb = hypot(self.vxs[i], self.vys[i]) + abs(self.ws[i]) * radius[i]
                acc = (hypot(forces[3 * i], forces[3 * i + 1]) / mass[i]
                       + abs(forces[3 * i + 2]) * radius[i] / inertia[i])
                denominator = vb + sqrt(vb * vb + 2.0 * acc * delta)
                if denominator > 0.0:
                    h = min(h, 2.0 * delta / denominator)
            h *= settings.step_scale
            segment = t_stop - self.segment_starts[self.stop_index]
            ceiling = settings.step_scale * min(_CEILING_FRACTION * self.damping_time, _SEGMENT_FRACTION * segment)
            h = min(max(h, _FLOOR_FRACTION * ceiling), ceiling)
            if self.h_prev > 0.0:
                h = min(h, self.growth * self.h_prev)
        remaining = t_stop - self.t
        if remaining <= h:
            h = remaining
        elif remaining < _LANDING_STEPS * h:
            # reach the stop in equal steps: a sudden short step would upset pymunk's warm start
            h = remaining / math.ceil(remaining / h)
        vmax = max(hypot(self.vxs[i], self.vys[i]) + abs(self.ws[i]) * engine.radius[i] for i in range(self.count))
        if vmax * h > _TUNNEL_FRACTION * engine.thinnest:
            raise SimulationError(
                f"simulate_contact: at t = {self.t:.6g} a vertex would move {vmax * h:.3g} in one step of {h:.3g}, "
                f"more than a quarter of the thinnest convex piece ({engine.thinnest:.3g}); the parts are too fast "
                "for the contact engine (tunnelling risk, docs/contact.md)")
        return h, remaining, t_stop

    def hold_field(self, h: float) -> list[tuple]:
        """Hold the field's resultant at the step midpoint; hand pymunk the exactly damped velocity as a force.

        Returns per part ``(vx, vy, w)`` of the free motion at the step's end, the free-flight displacement
        minus pymunk's ``h v`` (x, y, theta), and the lag ``h phi2 / phi1`` of the contact's velocity change.
        """
        count, engine = self.count, self.engine
        half = 0.5 * h
        t_mid = self.t + half
        if t_mid > self.field_end:
            self.forces = [0.0] * (3 * count)
        else:
            self.forces = self.wrench_at(t_mid, [self.xs[i] + half * self.vxs[i] for i in range(count)],
                                         [self.ys[i] + half * self.vys[i] for i in range(count)],
                                         [self.ths[i] + half * self.ws[i] for i in range(count)])
        forces, mass, inertia = self.forces, engine.mass, engine.inertia
        self.wrench_rows.extend(forces)
        free = []
        for i, body in enumerate(engine.bodies):
            d, phi1, phi2 = _decay_factors(engine.decay[i] * h)
            ax, ay, aw = forces[3 * i] / mass[i], forces[3 * i + 1] / mass[i], forces[3 * i + 2] / inertia[i]
            vxs, vys, ws = self.vxs[i], self.vys[i], self.ws[i]
            vx_new = vxs * d + ax * h * phi1
            vy_new = vys * d + ay * h * phi1
            w_new = ws * d + aw * h * phi1
            # free-flight displacement minus pymunk's h v: the correction added after the step
            free.append((vx_new, vy_new, w_new,
                         h * (vxs * (phi1 - 1.0) + ax * h * phi2),
                         h * (vys * (phi1 - 1.0) + ay * h * phi2),
                         h * (ws * (phi1 - 1.0) + aw * h * phi2),
                         h * phi2 / phi1))
            body.force = (mass[i] * (vx_new - vxs) / h, mass[i] * (vy_new - vys) / h)
            body.torque = inertia[i] * (w_new - ws) / h
        return free

    def finish_step(self, h: float, free: list[tuple]) -> tuple[bool, float]:
        """Read pymunk's velocities back, keep the contacts passive, correct and record the positions.

        Returns whether the step found a contact, and the bound on the travel of any vertex over it.
        """
        engine = self.engine
        bodies, radius = engine.bodies, engine.radius
        hypot = math.hypot
        velocities = []
        for body in bodies:
            v = body.velocity
            velocities.append([v.x, v.y, body.angular_velocity])
        count_now = len(engine.contacts)
        in_contact = count_now > self.count_before
        self.step_rows = (self.count_before, count_now)
        self.count_before = count_now
        if in_contact:
            _keep_contacts_passive(velocities, free, engine.mass, engine.inertia, bodies)
        # exact free flight, plus the contact impulses' velocity change du spread over the step like a held
        # force (h phi2/phi1 du, about h/2 du: the trapezoidal rule; in resting contact it cancels the push's
        # displacement exactly)
        step_travel = 0.0
        for i, body in enumerate(bodies):
            p = body.position
            th = body.angle
            vx, vy, w = velocities[i]
            vx_free, vy_free, w_free, cx, cy, cth, lag = free[i]
            dx = cx + lag * (vx - vx_free)
            dy = cy + lag * (vy - vy_free)
            dth = cth + lag * (w - w_free)
            step_travel += (h * (hypot(self.vxs[i], self.vys[i]) + abs(self.ws[i]) * radius[i]) + hypot(dx, dy)
                            + abs(dth) * radius[i])
            x, y, th = p.x + dx, p.y + dy, th + dth
            if dx != 0.0 or dy != 0.0:
                body.position = (x, y)
            if dth != 0.0:
                body.angle = th
            self.xs[i], self.ys[i], self.ths[i], self.vxs[i], self.vys[i], self.ws[i] = x, y, th, vx, vy, w
            self.states.extend((x, y, th, vx, vy, w))
        self.times.append(self.t)
        # pymunk warm-starts a contact with its last impulse J times h / h_prev, so growing the step by g
        # pushes the parts apart with an extra (g - 1) J: allow at most a quarter of the field's impulse
        # over one step (none during an impact, or with the field off)
        impulse = engine.step_impulse
        if impulse > 0.0:
            push = h * sum(hypot(self.forces[3 * i], self.forces[3 * i + 1]) for i in range(self.count))
            self.growth = 1.0 + min(_GROWTH_FREE - 1.0, _GROWTH_IMPULSE_SHARE * push / impulse)
        else:
            self.growth = _GROWTH_FREE
        return in_contact, step_travel

    def separated(self, in_contact: bool, step_travel: float) -> bool:
        """Gap bookkeeping: whether the parts are now farther apart than the separation margin."""
        margin, slop = self.margin, self.engine.slop
        if in_contact:
            self.gap, self.travelled = 0.0, 0.0
            return False
        self.travelled += step_travel
        if (self.travelled >= max(0.5 * self.gap, _REMEASURE_SLOPS * slop)
                or (margin is not None and self.gap + self.travelled > margin
                    and self.travelled >= max(_SEPARATION_STRIDE * margin, _REMEASURE_SLOPS * slop))):
            self.gap, self.travelled = self.engine.gap(self.xs, self.ys, self.ths), 0.0
        return margin is not None and self.gap - self.travelled > margin

    def relative_speed(self) -> float:
        """How fast part 0 moves on part 1: its centroid's velocity less part 1's rigid motion there, plus
        ``|omega_0 - omega_1|`` times its radius (length per time)."""
        dx, dy = self.xs[0] - self.xs[1], self.ys[0] - self.ys[1]
        ux = self.vxs[0] - (self.vxs[1] - self.ws[1] * dy)
        uy = self.vys[0] - (self.vys[1] + self.ws[1] * dx)
        return math.hypot(ux, uy) + abs(self.ws[0] - self.ws[1]) * self.engine.radius[0]

    def try_seated(self, drift: float | None) -> bool:
        """After :data:`~fieldassembly.physics.contact.seated.SEAT_STEPS` seated steps under a field constant in
        time, finish the run in closed form (:mod:`fieldassembly.physics.contact.seated`); whether it did."""
        engine = self.engine
        if drift is None or self.count != 2 or engine.statics or self.seated_steps < SEAT_STEPS:
            return False
        if self.seat_wait > 0:
            self.seat_wait -= 1
            return False
        if not _field_constant(self.fld, self.t, self.t1):
            return False
        lo, hi = self.step_rows
        # copies: a view would keep the arrays from growing
        rows = np.frombuffer(engine.contacts, dtype=float)[lo:hi].reshape(-1, _CONTACT_COLUMNS).copy()
        state = np.frombuffer(self.states, dtype=float)[-STATE_SIZE * self.count:].copy()
        tail = seated_tail(engine, self.wrench_at, self.t, self.t1, state, rows, drift)
        if tail is None:
            # a check failed: step on, and try again after as many steps as it has waited so far (doubling)
            self.seat_wait = self.seat_backoff
            self.seat_backoff *= 2
            return False
        self._append(tail, rows)
        return True

    def _append(self, tail: SeatedTail, rows: np.ndarray) -> None:
        """Record the closed-form tail as steps, each with the last step's contact points carried along by P2."""
        engine = self.engine
        before = np.frombuffer(self.states, dtype=float)[-STATE_SIZE * self.count:].copy()
        # each recorded step holds the field's wrench at its start: now, then at every sample but the last
        self.wrench_rows.extend(self.wrench_at(self.t, self.xs, self.ys, self.ths))
        for k in range(len(tail.times) - 1):
            self.wrench_rows.extend(tail.wrenches[k])
        px, py = rows[:, 1] - before[STATE_SIZE], rows[:, 2] - before[STATE_SIZE + 1]
        samples = len(tail.times)
        first_step = len(self.times)
        self.times.extend(tail.times.tolist())
        self.states.extend(tail.states.ravel().tolist())
        # every sample's rows at once: (samples, points, columns), each turned and carried with P2
        turn = tail.states[:, STATE_SIZE + 2] - before[STATE_SIZE + 2]
        c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
        moved = np.broadcast_to(rows, (samples, *rows.shape)).copy()
        moved[:, :, 0] = (first_step + np.arange(samples))[:, None]
        moved[:, :, 1] = tail.states[:, STATE_SIZE][:, None] + c * px - s * py
        moved[:, :, 2] = tail.states[:, STATE_SIZE + 1][:, None] + s * px + c * py
        moved[:, :, 3] = c * rows[:, 3] - s * rows[:, 4]
        moved[:, :, 4] = s * rows[:, 3] + c * rows[:, 4]
        engine.contacts.extend(moved.ravel().tolist())
        self.n += samples
        self.t = float(tail.times[-1])
        last = tail.states[-1]
        for i in range(self.count):
            (self.xs[i], self.ys[i], self.ths[i], self.vxs[i], self.vys[i],
             self.ws[i]) = (float(v) for v in last[STATE_SIZE * i:STATE_SIZE * (i + 1)])

    def result(self, status: str) -> ContactRun:
        engine, count = self.engine, self.count
        self.wrench_rows.extend(self.wrench_at(self.t, self.xs, self.ys, self.ths))
        times_arr = np.frombuffer(self.times, dtype=float).copy()
        states_arr = np.frombuffer(self.states, dtype=float).reshape(len(times_arr), STATE_SIZE * count).copy()
        wrench_arr = np.frombuffer(self.wrench_rows, dtype=float).reshape(len(times_arr), 3 * count).copy()
        table = np.frombuffer(engine.contacts, dtype=float).reshape(-1, _CONTACT_COLUMNS).copy()
        first = None
        max_depth = 0.0
        final: tuple[ContactPoint, ...] = ()
        if len(table):
            first = float(times_arr[int(table[0, 0])])
            max_depth = self.deepest
            last_step = len(times_arr) - 1
            final = _contact_points(table[table[:, 0] == last_step], times_arr)
        for arr in (times_arr, states_arr, wrench_arr, table):
            arr.setflags(write=False)
        return ContactRun(
            parts=engine.parts, static_parts=engine.statics, times=times_arr, states=states_arr,
            wrenches=wrench_arr, first_contact_time=first, max_penetration=max_depth, status=status,
            final_contact=final, damping=engine.damping, slop=engine.slop, settings=self.settings,
            contact_table=table)


def run_steps(engine, fld: Field, y0: np.ndarray, t0: float, t1: float, margin: float | None,
              settle: float | None, settled, latch: SignalLatch, seat_drift: float | None = None) -> ContactRun:
    """Step the engine's space from ``t0`` to ``t1`` (or until separated, settled or seated); the recorded run."""
    run = _Stepper(engine, fld, y0, t0, t1, margin)
    max_steps = engine.settings.max_steps
    hypot = math.hypot
    status = "separated" if margin is not None and run.gap > margin else "duration"
    while status != "separated":
        if run.n >= max_steps:
            raise SimulationError(
                f"simulate_contact: reached ContactSettings.max_steps = {max_steps} at t = {run.t:.6g}, before "
                f"t_end = {t1:.6g} (last step {run.h_prev:.3g}); raise max_steps, shorten the run, or stop it "
                "earlier with separation_margin or settle_speed")
        h, remaining, t_stop = run.choose_step()
        free = run.hold_field(h)
        engine.step_index = run.n + 1
        engine.step_impulse = 0.0
        engine.space.step(h)
        latch.deliver()
        run.n += 1
        run.t = t_stop if h == remaining else run.t + h
        run.h_prev = h
        in_contact, step_travel = run.finish_step(h, free)
        if in_contact:
            run.deepest = max(run.deepest, engine.overlap_depth())
        if run.separated(in_contact, step_travel):
            status = "separated"
            break
        run.seated_steps = run.seated_steps + 1 if in_contact and run.count == 2 and \
            run.relative_speed() < engine.slop else 0
        if run.t < t1 and run.try_seated(seat_drift):
            status = "seated"
            break
        if settle is not None and all(hypot(run.vxs[i], run.vys[i]) < settle and abs(run.ws[i]) * engine.radius[i] < settle
                                      for i in range(run.count)):
            if run.field_is_off(run.t):
                status = "settled"
                break
        if settled is not None and run.t < t1 and run.field_is_off(run.t):
            if settled(run.t, np.frombuffer(run.states, dtype=float)[-STATE_SIZE * run.count:]):
                status = "settled"
                break
        if run.t >= t1:
            break
    return run.result(status)
