"""Dry (Coulomb) friction plus viscous damping between a part and the surface, with stick–slip.

Frames, units and symbols are in ``docs/conventions.md``.

Model and units
---------------
The part is a rigid lamina pressed on the surface by its weight, spread uniformly: the normal load
per unit area is ``p = rho g`` (``rho`` mass per area, ``g`` the normal acceleration in length/time²,
so ``p`` is a force per area like the fields). Field forces are in-plane and do not change it.
Friction acts per unit area against the local sliding velocity ``v(p) = v_c + omega × (p - c)``:

* sliding: ``f = -mu_k p v(p)/|v(p)|``, on top of the viscous ``-k v(p)`` (paper eq. 3);
* sticking (the part at rest): any ``f`` with ``|f| <= mu_s p`` at every point.

For a rigid motion with instantaneous center ``q`` the friction resultants are exact integrals of
the distance to ``q`` (:func:`fieldassembly.geometry.polygons.radial_integrals`); pure translation gives
``F = -mu p S v/|v|`` with no torque. When ``q`` is far from the part (nearly pure translation) the
closed forms cancel catastrophically, and the then-analytic integrand is integrated by Gauss
quadrature instead, exact to rounding.

The stick test is the proper one for coupled translation and rotation: the part holds when the
wrench the field applies lies in the static limit set ``{∫ f : |f| <= mu_s p}``. With the dissipation
``N(xi) = p ∫ |v_xi(p)| dA`` of a twist ``xi = (v, omega)``, the wrench ``W`` holds iff
``max_xi (xi · W)/N(xi) <= mu_s``; the maximizer is the direction the part starts to slip in
(maximal dissipation). :func:`holding_ratio` computes it by a convex minimization.

Integration is event-driven, without regularization and without chattering: slip phases are
integrated with LSODA (slow slip is stiff, see :class:`FrictionSettings`); a slip ends when the twist reverses or decays below ``stop_speed`` within a
step, at the minimizing time on the step's dense output; the stick test then decides between sticking
and slipping on in the maximizing direction; a stick phase ends at the first time the applied
wrench leaves the static limit set (found by scanning and ``brentq``).

The paper (section 2.3) argues that Coulomb friction makes potential fields stall short of their
equilibrium. For the linear radial field of stiffness ``beta`` the stall region is a disk:
``beta S r <= mu_s rho g S``, so ``r_dead = mu_s rho g / beta`` (:func:`radial_dead_zone`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
import shapely
from scipy import optimize, special
from scipy.integrate import DOP853, LSODA, Radau
from shapely.geometry import Polygon

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError, SimulationError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import radial_integrals
from fieldassembly.geometry.pose import Pose, rotation_matrix
from fieldassembly.physics.fields.base import Field, FieldSum, Wrench
from fieldassembly.physics.fields.profiles import Constant, FadeOut, UserProfile
from fieldassembly.validators import integer, number, positive

__all__ = [
    "CoulombFriction",
    "FrictionSettings",
    "friction_wrench",
    "HoldingTest",
    "holding_ratio",
    "FrictionTrajectory",
    "simulate_with_friction",
    "radial_dead_zone",
    "radial_stop_position",
]


@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction coefficients and the normal load model.

    Parameters
    ----------
    static : float
        mu_s >= 0, the static coefficient.
    kinetic : float
        mu_k, with 0 <= mu_k <= mu_s.
    gravity : float
        Normal acceleration g > 0 (length/time²); the normal load per unit area is ``rho g``.

    Raises
    ------
    InvalidFieldError
        For negative coefficients, ``kinetic > static`` or ``gravity <= 0``.
    """

    static: float
    kinetic: float
    gravity: float = 1.0

    def __post_init__(self) -> None:
        mu_s = number(self.static, "CoulombFriction.static")
        mu_k = number(self.kinetic, "CoulombFriction.kinetic")
        g = number(self.gravity, "CoulombFriction.gravity")
        if mu_s < 0 or mu_k < 0:
            raise InvalidFieldError(f"CoulombFriction: expected coefficients >= 0, got static={mu_s!r}, kinetic={mu_k!r}")
        if mu_k > mu_s:
            raise InvalidFieldError(
                f"CoulombFriction: expected kinetic <= static, got kinetic={mu_k!r} > static={mu_s!r}"
            )
        if g <= 0:
            raise InvalidFieldError(f"CoulombFriction.gravity: expected > 0, got {self.gravity!r}")
        object.__setattr__(self, "static", mu_s)
        object.__setattr__(self, "kinetic", mu_k)
        object.__setattr__(self, "gravity", g)


@dataclass(frozen=True)
class FrictionSettings:
    """Integration settings for :func:`simulate_with_friction`.

    Parameters
    ----------
    rtol, atol : float
        DOP853 tolerances of the slip phases.
    max_step : float
        Largest slip step (time units).
    stop_speed : float
        Speed (length/time) below which a decelerating slip is taken to have stopped. The stick test
        then allows the applied wrench to exceed the static limit by the viscous wrench at this
        speed, so a part creeping towards the edge of its dead zone does not stick and slip forever.
    scan_step : float
        Time step (time units) of the scan for the end of a stick phase in a time-varying field.
    max_switches : int
        Cap on stick/slip switches.
    max_steps : int
        Budget of slip steps for one run; reaching it raises SimulationError.
    method : {"LSODA", "Radau", "DOP853"}
        Integrator of the slip phases. Slipping slowly is stiff: a velocity that deviates from the
        friction direction relaxes at the rate ``mu_k g / |v|``, unbounded as the part comes to rest,
        so the default is LSODA (it switches to BDF when the slip stiffens). Radau is slower and the
        most accurate; the explicit DOP853 crawls near stops.
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    max_step: float = math.inf
    stop_speed: float = 1e-9
    scan_step: float = 0.02
    max_switches: int = 10_000
    method: str = "LSODA"
    max_steps: int = 200_000

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "max_step", "stop_speed", "scan_step"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise InvalidFieldError(f"FrictionSettings.{name}: expected a number > 0, got {value!r}")
        integer(self.max_switches, "FrictionSettings.max_switches", 1)
        integer(self.max_steps, "FrictionSettings.max_steps", 1)
        if self.method not in _SOLVERS:
            raise InvalidFieldError(f"FrictionSettings.method: expected one of {tuple(_SOLVERS)}, got {self.method!r}")


_SOLVERS = {"LSODA": LSODA, "Radau": Radau, "DOP853": DOP853}


_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])


@lru_cache(maxsize=256)
def _quadrature_local(part: Part, order: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Gauss points (relative to the centroid, part frame) and weights over the part's area.

    Constrained Delaunay triangles with a collapsed Gauss rule (exact to degree 2 order - 1).
    """
    polygon = Polygon(part.vertices_local, list(part.holes_local))
    tris = [np.asarray(t.exterior.coords)[:3] for t in shapely.constrained_delaunay_triangles(polygon).geoms
            if t.area > 0]
    xj, wj = special.roots_jacobi(order, 1.0, 0.0)
    xl, wl = special.roots_legendre(order)
    u, v = (1.0 + xj) / 2.0, (1.0 + xl) / 2.0
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ref = np.stack([uu.ravel(), (vv * (1.0 - uu)).ravel()], axis=-1)
    ref_w = np.outer(wj / 4.0, wl / 2.0).ravel()
    points, weights = [], []
    for a, b, c in tris:
        jac = abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
        points.append(a + ref[:, :1] * (b - a) + ref[:, 1:] * (c - a))
        weights.append(ref_w * jac)
    pts = np.concatenate(points) - part.centroid
    return pts, np.concatenate(weights)


def _unit_friction(part: Part, rings: list[np.ndarray], c: np.ndarray,
                   v: np.ndarray, omega: float, theta: float) -> tuple[np.ndarray, float, float]:
    """Friction force, torque and dissipation per unit normal pressure and unit coefficient.

    Returns ``(F, T, N)`` with ``F = -∫ v̂``, ``T = -∫ (p - c) × v̂`` and ``N = ∫ |v|``. With the
    instantaneous center q within 4 part radii these are the closed-form distance integrals; farther
    out those cancel badly (the terms grow like |q - c|), but the integrand is analytic over the
    part, so Gauss quadrature is exact to rounding; ``omega = 0`` is pure translation.
    """
    speed = float(math.hypot(v[0], v[1]))
    if speed == 0.0 and omega == 0.0:
        return np.zeros(2), 0.0, 0.0
    if omega == 0.0:
        return -part.area * v / speed, 0.0, speed * part.area
    if speed <= 4.0 * part.radius * abs(omega):
        q = c + _ROT90 @ v / omega
        ints = radial_integrals(rings, q)
        sign = math.copysign(1.0, omega)
        force = -sign * (_ROT90 @ ints.direction)
        torque = -sign * (ints.distance + float((q - c) @ ints.direction))
        return force, float(torque), abs(omega) * ints.distance
    pts_local, weights = _quadrature_local(part)
    r = pts_local @ rotation_matrix(theta).T
    vel = v + omega * np.stack([-r[:, 1], r[:, 0]], axis=-1)
    mag = np.hypot(vel[:, 0], vel[:, 1])
    unit = vel / mag[:, None]
    force = -(weights @ unit)
    torque = -float(weights @ (r[:, 0] * unit[:, 1] - r[:, 1] * unit[:, 0]))
    return force, torque, float(weights @ mag)


def friction_wrench(part: Part, pose, velocity, coefficient: float, gravity: float = 1.0) -> Wrench:
    """Exact sliding-friction resultant on ``part`` moving with centroid velocity ``(vx, vy, omega)``.

    Parameters
    ----------
    part : Part
    pose : Pose or (x, y, theta)
    velocity : (vx, vy, omega)
        Centroid velocity (length/time) and angular velocity (rad/time); zero gives zero.
    coefficient : float
        Kinetic coefficient mu_k >= 0.
    gravity : float
        Normal acceleration g > 0; the pressure is ``part.density * g``.

    Returns
    -------
    Wrench
        Force (world) and torque about the centroid.

    Examples
    --------
    >>> sq = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> friction_wrench(sq, (0, 0, 0), (2.0, 0.0, 0.0), 0.5).force_world.tolist()
    [-0.5, -0.0]
    """
    pose = Pose.coerce(pose)
    vel = np.asarray(velocity, dtype=float).reshape(3)
    c = part.centroid_world(pose)
    force, torque, _ = _unit_friction(part, part.rings_world(pose), c, vel[:2], float(vel[2]), pose.theta)
    scale = float(coefficient) * part.density * float(gravity)
    return Wrench(force * scale, torque * scale)


@dataclass(frozen=True)
class HoldingTest:
    """Whether static friction can hold a wrench.

    Attributes
    ----------
    ratio : float
        ``max_xi (xi · W) / N(xi)`` with N per unit coefficient: the smallest mu_s that holds W.
    direction : (3,) array
        The maximizing twist ``(vx, vy, omega)``, unit length in ``(v, omega R)``: the direction the
        part starts to slip in when it does not hold.
    """

    ratio: float
    direction: np.ndarray


class _Limits:
    """Per-part constants of the static limit set (pose independent)."""

    def __init__(self, part: Part):
        self.part = part
        self.reach = max(part.radius, 1e-12)
        rings_c = [r - part.centroid for r in part.rings_local]
        # largest torque about the centroid any friction distribution gives: ∫ |p - c|
        self.torque_about_centroid = radial_integrals(rings_c, np.zeros(2)).distance

        def spread(q):
            return radial_integrals(rings_c, q).distance

        def grad(q):
            return -radial_integrals(rings_c, q).direction

        res = optimize.minimize(spread, np.zeros(2), jac=grad, method="BFGS", options={"gtol": 1e-12})
        # largest torque with zero net force: rotation about the area's geometric median
        self.median_local = res.x + part.centroid
        self.pure_torque = float(res.fun)


def _ratio(part: Part, rings, c, theta: float, force: np.ndarray, torque: float, limits: _Limits,
           hint: np.ndarray | None = None) -> HoldingTest:
    """Exact holding ratio: 1 / min{N(xi) : xi · W = 1}, in scaled twist coordinates (v, omega R)."""
    r = limits.reach
    w = np.array([force[0], force[1], torque / r])
    norm2 = float(w @ w)
    if norm2 == 0.0:
        return HoldingTest(0.0, np.zeros(3))
    base = w / norm2
    # an orthonormal basis of the plane w · x = 0
    _, _, vt = np.linalg.svd(w[None, :])
    e1, e2 = vt[1], vt[2]

    def parts(ab):
        x = base + ab[0] * e1 + ab[1] * e2
        f, t, n = _unit_friction(part, rings, c, x[:2], x[2] / r, theta)
        grad_x = np.array([-f[0], -f[1], -t / r])  # dN/dx in scaled coordinates
        return n, np.array([grad_x @ e1, grad_x @ e2])

    x0 = np.zeros(2)
    if hint is not None and float(hint @ w) > 0:
        h = hint / float(hint @ w)
        x0 = np.array([(h - base) @ e1, (h - base) @ e2])
    res = optimize.minimize(parts, x0, jac=True, method="BFGS", options={"gtol": 1e-13, "maxiter": 200})
    x = base + res.x[0] * e1 + res.x[1] * e2
    ratio = 1.0 / float(res.fun) if res.fun > 0 else math.inf
    direction = np.array([x[0], x[1], x[2] / r]) / float(np.linalg.norm(x))
    return HoldingTest(ratio, direction)


def holding_ratio(part: Part, pose, wrench: Wrench, gravity: float = 1.0) -> HoldingTest:
    """The smallest static coefficient that holds ``wrench`` on ``part`` at rest at ``pose``.

    Parameters
    ----------
    part : Part
    pose : Pose or (x, y, theta)
    wrench : Wrench
        Applied force (world) and torque about the centroid.
    gravity : float
        Normal acceleration g > 0.

    Returns
    -------
    HoldingTest
        The part holds iff ``ratio <= mu_s``. For a pure force the ratio is ``|F| / (rho g S)``.
    """
    pose = Pose.coerce(pose)
    limits = _Limits(part)
    test = _ratio(part, part.rings_world(pose), part.centroid_world(pose), pose.theta,
                  np.asarray(wrench.force_world, dtype=float), float(wrench.torque), limits)
    pressure = part.density * float(gravity)
    return HoldingTest(test.ratio / pressure, test.direction)


# ----------------------------------------------------------------------------------------------
# Simulation
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FrictionTrajectory:
    """The motion of one part with Coulomb plus viscous friction.

    Attributes
    ----------
    part : Part
    times : (N,) array
    states : (N, 6) array
        ``(x, y, theta, vx, vy, omega)`` of the centroid.
    phases : tuple of (float, float, str)
        ``(start, end, "stick" | "slip")`` in order.
    stuck : bool
        Whether the run ended sticking.
    """

    part: Part
    times: np.ndarray
    states: np.ndarray
    phases: tuple[tuple[float, float, str], ...]
    stuck: bool

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1].copy()

    @property
    def final_pose(self) -> Pose:
        s = self.states[-1]
        return self.part.pose_from_centroid(s[:2], s[2])

    @property
    def poses(self) -> np.ndarray:
        out = np.empty((len(self.states), 3))
        for i, s in enumerate(self.states):
            p = self.part.pose_from_centroid(s[:2], s[2])
            out[i] = (p.x, p.y, p.theta)
        return out


def _static_after(fld: Field, time: float) -> bool:
    """Whether the field no longer changes with time after ``time``."""
    if isinstance(fld, FieldSum):
        return all(_static_after(f, time) for f in fld.fields)
    profile = getattr(fld, "profile", None)
    inner = getattr(fld, "field", None)
    if isinstance(inner, Field) and profile is None:
        return _static_after(inner, time)
    if isinstance(profile, Constant):
        return time >= profile.start
    if isinstance(profile, FadeOut):
        return time >= profile.t0 + profile.duration
    if isinstance(profile, UserProfile):
        return time >= profile.support[1]
    return False


class _FrictionSystem:
    def __init__(self, part: Part, fld: Field, damping: float, friction: CoulombFriction, settings: FrictionSettings):
        self.steps = 0
        self.part = part
        self.field = fld
        self.damping = damping
        self.friction = friction
        self.settings = settings
        self.pressure = part.density * friction.gravity
        self.limits = _Limits(part)
        self.inv_mass = 1.0 / part.mass
        self.inv_inertia = 1.0 / part.inertia
        self.decay = damping / part.density
        self.rings_c = [r - part.centroid for r in part.rings_local]
        self.hint: np.ndarray | None = None
        # a part is "moving" at speeds above stop_speed, measured at its reach for rotation
        self.reach = self.limits.reach

    def geometry(self, y: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        rot = rotation_matrix(y[2])
        c = y[:2]
        return [r @ rot.T + c for r in self.rings_c], c

    def applied(self, t: float, y: np.ndarray) -> Wrench:
        return self.field.wrench(self.part, self.part.pose_from_centroid(y[:2], y[2]), t)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        w = self.applied(t, y)
        rings, c = self.geometry(y)
        f, tq, _ = _unit_friction(self.part, rings, c, y[3:5], float(y[5]), float(y[2]))
        scale = self.friction.kinetic * self.pressure
        out = np.empty(6)
        out[0:3] = y[3:6]
        out[3:5] = (w.force_world + scale * f) * self.inv_mass - self.decay * y[3:5]
        out[5] = (w.torque + scale * tq) * self.inv_inertia - self.decay * y[5]
        return out

    def speed(self, y: np.ndarray) -> float:
        return float(math.hypot(math.hypot(y[3], y[4]), y[5] * self.reach))

    def holds(self, t: float, y: np.ndarray) -> tuple[bool, HoldingTest]:
        """The stick test at rest: applied wrench inside the static limit set (with the stop tolerance)."""
        w = self.applied(t, y)
        force, torque = np.asarray(w.force_world, dtype=float), float(w.torque)
        p = self.pressure
        allowance = self.friction.static + self.damping * self.settings.stop_speed / p
        fmag = float(math.hypot(force[0], force[1]))
        inner = fmag / (p * self.part.area) + abs(torque) / (p * self.limits.pure_torque)
        if inner <= allowance * (1.0 - 1e-12):
            return True, HoldingTest(inner, np.zeros(3))
        rings, c = self.geometry(y)
        test = _ratio(self.part, rings, c, float(y[2]), force, torque, self.limits, self.hint)
        self.hint = np.array([test.direction[0], test.direction[1], test.direction[2] * self.reach])
        ratio = test.ratio / p
        return ratio <= allowance, HoldingTest(ratio, test.direction)


def simulate_with_friction(part: Part, field: Field, pose, damping: float, friction: CoulombFriction,
                           duration: float, velocity=(0.0, 0.0, 0.0), t_start: float = 0.0,
                           settings: FrictionSettings | None = None) -> FrictionTrajectory:
    """Simulate one part under a field with viscous damping and Coulomb stick–slip friction.

    Parameters
    ----------
    part : Part
    field : Field
        Read at the simulation time.
    pose : Pose or (x, y, theta)
        Initial pose of the part's frame.
    damping : float
        Viscous damping per unit area k > 0.
    friction : CoulombFriction
    duration : float
        Time span > 0.
    velocity : (vx, vy, omega)
        Initial centroid velocity.
    t_start : float
        Time the run starts at (the profiles' clock).
    settings : FrictionSettings, optional

    Returns
    -------
    FrictionTrajectory

    Raises
    ------
    InvalidFieldError
        For bad damping or duration.
    SimulationError
        For a failed step, more than ``max_switches`` stick/slip switches, or more than ``max_steps``
        slip steps.
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    if not isinstance(field, Field):
        raise InvalidFieldError(f"field: expected a Field, got {type(field).__name__}")
    if not isinstance(friction, CoulombFriction):
        raise InvalidFieldError(f"friction: expected a CoulombFriction, got {type(friction).__name__}")
    k = positive(damping, "damping")
    duration = positive(duration, "duration")
    settings = settings or FrictionSettings()
    system = _FrictionSystem(part, field, k, friction, settings)
    pose = Pose.coerce(pose)
    c0 = part.centroid_world(pose)
    vel = np.asarray(velocity, dtype=float).reshape(3)
    y = np.array([c0[0], c0[1], pose.theta, vel[0], vel[1], vel[2]])
    t = float(t_start)
    t_end = t + duration
    times, states = [t], [y.copy()]
    phases: list[tuple[float, float, str]] = []
    stops = sorted({b for b in field.breakpoints() if t < b < t_end} | {t_end})
    switches = 0
    mode = "slip" if system.speed(y) > settings.stop_speed else "test"
    seed_speed = 100.0 * settings.stop_speed
    while t < t_end:
        switches += 1
        if switches > settings.max_switches:
            raise SimulationError(
                f"more than {settings.max_switches} stick/slip switches before t = {t:.6g}; "
                "raise FrictionSettings.max_switches or stop_speed"
            )
        if mode == "test":
            ok, test = system.holds(t, y)
            if ok:
                mode = "stick"
            else:
                y = y.copy()
                y[3:6] = _seed(test.direction, seed_speed, system.reach)
                mode = "slip"
            continue
        if mode == "stick":
            t_break, test = _stick_until(system, t, y, t_end, stops)
            phases.append((t, t_break, "stick"))
            if t_break >= t_end:
                times.append(t_end)
                states.append(y.copy())
                return FrictionTrajectory(part, np.asarray(times), np.asarray(states), tuple(phases), True)
            t = t_break
            y = y.copy()
            y[3:6] = _seed(test.direction, seed_speed, system.reach)
            times.append(t)
            states.append(y.copy())
            mode = "slip"
            continue
        t_new, y, stopped = _slip(system, t, y, t_end, stops, times, states, seed_speed)
        phases.append((t, t_new, "slip"))
        t = t_new
        if stopped:
            y = y.copy()
            y[3:6] = 0.0
            states[-1] = y.copy()
            mode = "test"
    stuck = bool(phases and phases[-1][2] == "stick")
    return FrictionTrajectory(part, np.asarray(times), np.asarray(states), tuple(phases), stuck)


def _seed(direction: np.ndarray, speed: float, reach: float) -> np.ndarray:
    scaled = np.array([direction[0], direction[1], direction[2] * reach])
    norm = float(np.linalg.norm(scaled))
    if norm == 0.0:
        return np.zeros(3)
    scaled = scaled / norm * speed
    return np.array([scaled[0], scaled[1], scaled[2] / reach])


def _stick_until(system: _FrictionSystem, t: float, y: np.ndarray, t_end: float, stops: Sequence[float]):
    """First time after t the applied wrench breaks the stick, or t_end."""
    if _static_after(system.field, t):
        return t_end, None
    step = system.settings.scan_step
    grid = sorted({*np.arange(t + step, t_end, step).tolist(), *[s for s in stops if s > t], t_end})
    prev = t
    for tk in grid:
        ok, test = system.holds(tk, y)
        if not ok:
            def excess(s: float) -> float:
                return system.holds(s, y)[1].ratio - (system.friction.static
                                                      + system.damping * system.settings.stop_speed / system.pressure)

            lo = prev
            if excess(lo) >= 0.0:
                return lo, system.holds(lo, y)[1]
            root = optimize.brentq(excess, lo, tk, xtol=1e-12)
            hi = min(root + 1e-12, tk)
            return hi, system.holds(hi, y)[1]
        if _static_after(system.field, tk):
            return t_end, None
        prev = tk
    return t_end, None


def _slip(system: _FrictionSystem, t: float, y: np.ndarray, t_end: float, stops: Sequence[float],
          times: list, states: list, seed_speed: float):
    """Integrate a slip phase until it stops or reaches t_end. Returns (t, y, stopped)."""
    s = system.settings
    peak = system.speed(y)
    for t_stop in [b for b in stops if b > t]:
        solver = _SOLVERS[s.method](system.rhs, t, y, t_stop, rtol=s.rtol, atol=s.atol, max_step=s.max_step)
        while solver.status == "running":
            t_prev, y_prev = solver.t, solver.y.copy()
            system.steps += 1
            if system.steps > s.max_steps:
                raise SimulationError(f"the slip integration used its budget of {s.max_steps} steps before "
                                      f"t = {solver.t:.6g} (FrictionSettings.max_steps)")
            message = solver.step()
            if solver.status == "failed":
                raise SimulationError(f"slip integration failed at t = {solver.t:.6g}: {message}")
            y_new = solver.y
            speed_prev, speed_new = system.speed(y_prev), system.speed(y_new)
            reversed_ = _twist_dot(system, y_prev, y_new) < 0.0
            slowing = speed_new < speed_prev and speed_new <= s.stop_speed and peak > 2.0 * seed_speed
            if reversed_ or slowing:
                interp = solver.dense_output()
                res = optimize.minimize_scalar(lambda u: system.speed(interp(u)), bounds=(t_prev, solver.t),
                                               method="bounded", options={"xatol": 1e-13})
                t_star = float(res.x)
                y_star = interp(t_star)
                times.append(t_star)
                states.append(y_star.copy())
                return t_star, y_star, True
            peak = max(peak, speed_new)
            times.append(solver.t)
            states.append(y_new.copy())
        t, y = solver.t, solver.y.copy()
    return t, y, False


def _twist_dot(system: _FrictionSystem, a: np.ndarray, b: np.ndarray) -> float:
    """Kinetic-energy inner product of two states' twists."""
    return float(system.part.mass * (a[3] * b[3] + a[4] * b[4]) + system.part.inertia * a[5] * b[5])


# ----------------------------------------------------------------------------------------------
# Dead zones in closed form
# ----------------------------------------------------------------------------------------------


def radial_dead_zone(friction: CoulombFriction, density: float, beta: float = 1.0, kind: str = "static") -> float:
    """Radius within which a linear radial field of stiffness ``beta`` cannot move a part.

    The field pulls with ``F = beta S r`` (eq. 7) and static friction holds up to ``mu_s rho g S``,
    so the part sticks for ``r <= mu_s rho g / beta`` (length units), whatever its shape: the
    radial field exerts no torque, so the stick test is a pure force test. ``kind="kinetic"`` gives
    ``mu_k rho g / beta``, the radius a heavily damped part creeps towards.

    >>> round(radial_dead_zone(CoulombFriction(0.2, 0.1, gravity=9.81), density=1.0, beta=2.0), 12)
    0.981
    """
    if kind not in ("static", "kinetic"):
        raise InvalidFieldError(f"kind: expected 'static' or 'kinetic', got {kind!r}")
    rho = number(density, "density")
    b = number(beta, "beta")
    if rho <= 0 or b <= 0:
        raise InvalidFieldError(f"radial_dead_zone: expected density > 0 and beta > 0, got {density!r}, {beta!r}")
    mu = friction.static if kind == "static" else friction.kinetic
    return mu * rho * friction.gravity / b


def radial_stop_position(x0: float, density: float, damping: float, friction: CoulombFriction,
                         beta: float = 1.0) -> float:
    """Where a part released at rest at signed offset ``x0`` stops in a linear radial field (closed form).

    Each swing obeys ``rho x'' + k x' + beta x = ± mu_k rho g``: a damped oscillation about the
    shifted center ``± x_k`` (``x_k = mu_k rho g / beta``). Underdamped, the next turning point is
    ``x_{n+1} = s x_k - (x_n - s x_k) exp(-a pi / lam)`` with ``s = sign(x_n)``, ``a = k/(2 rho)``,
    ``lam = sqrt(beta/rho - a²)``; the part sticks at the first turning point inside the static dead
    zone. Critically or over-damped, it creeps to ``s x_k`` without overshoot.
    """
    rho = number(density, "density")
    k = number(damping, "damping")
    b = number(beta, "beta")
    x = number(x0, "x0")
    x_s = radial_dead_zone(friction, rho, b, "static")
    x_k = radial_dead_zone(friction, rho, b, "kinetic")
    a = k / (2.0 * rho)
    disc = b / rho - a * a
    for _ in range(100_000):
        if abs(x) <= x_s:
            return x
        s = math.copysign(1.0, x)
        if disc <= 0.0:
            return s * x_k
        x = s * x_k - (x - s * x_k) * math.exp(-a * math.pi / math.sqrt(disc))
    raise SimulationError("radial_stop_position: no stop after 100000 swings")
