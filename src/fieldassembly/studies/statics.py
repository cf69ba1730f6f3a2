"""Statics: potentials of parts in static fields, their equilibria and orientation landscapes.

Frames, units and symbols are in ``docs/conventions.md``.

The paper (section 1.3) argues that a dynamic curl field beats the static potential fields that came
before it: a sequence of squeeze fields orients a part only up to symmetry and needs a plan per part,
an elliptic field leaves two stable orientations (none for a square), and a radial-plus-gravity field
needs a pivot point distinct from the centroid. This module makes that argument computable.

Potential of a part
-------------------
A static potential field is ``f = -grad V`` for a potential density ``V(p)`` (energy per unit area).
The potential energy of a part at centroid ``c`` and angle ``theta`` is ``U = ∫_part V dA``, exact
for every field handled here:

* affine ``f = A p + b`` with symmetric A (radial, elliptic, the linear radial-plus-gravity field,
  pushes): ``V = -½ pᵀ A p - b·p``, so ``U = -½ tr(A (J_w + S c cᵀ)) - S b·c`` from the mass moments
  (``J_w = R J Rᵀ``);
* a constant push confined to a half-plane ``m·p <= o`` and parallel to ``m`` (each half of a
  squeeze field): ``V = -(b·m)(m·p - o)`` inside, 0 outside, so ``U`` follows from the moments of
  the part clipped at the line; a unit squeeze gives ``U = ∫ |signed distance to the line| dA``;
* the constant-magnitude radial field of Kavraki and Lamiraux (paper ref. [8]),
  ``f = -beta (p - o)/|p - o|`` (:class:`UnitRadial`): ``V = beta |p - o|``; its area integrals are
  turned into edge integrals by the divergence theorem and evaluated in closed form
  (:func:`radial_integrals`).

Equilibria
----------
Every field here is convex in translation (or affine, where the translational equilibrium is a
linear solve), so for each orientation the translational equilibrium ``c*(theta)`` is found by
root finding on the exact force; a translation the potential does not depend on (along a squeeze
line) is reported as a free direction. The *reduced torque* ``tau(theta) = T(c*(theta), theta)`` is
``-dU*/dtheta`` of the reduced potential; its roots are bracketed on a grid and refined by
``brentq`` on the exact torque, and classified by the sign change (stable where ``tau`` goes from
+ to -). For purely affine fields the reduced torque is the closed-form sinusoid
``tau = a_xy (Jxx - Jyy) + (a_yy - a_xx) Jxy`` (docs/notes.md, resultants of affine fields) and its roots
and slopes are exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy import optimize

from fieldassembly.errors import InvalidFieldError, InvalidGeometryError
from fieldassembly.geometry.clipping import clip_rings_halfplane
from fieldassembly.geometry.moments import ring_moments
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import radial_integrals
from fieldassembly.geometry.pose import Pose, angle_in_period, rotation_matrix
from fieldassembly.physics.fields.affine import Affine, AffineField, Curl, Push
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.nonaffine import UnitRadial, squeeze
from fieldassembly.physics.fields.profiles import Constant, Profile
from fieldassembly.validators import number, pair

__all__ = [
    "Equilibrium",
    "equilibria",
    "OrientationLandscape",
    "orientation_landscape",
    "default_landscape_fields",
    "PotentialModel",
    "potential_terms",
    "ReducedTorque",
    "critical_points",
    "STABILITIES",
]

TWO_PI = 2.0 * math.pi
STABILITIES = ("stable", "unstable", "neutral")


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _static_gain(profile: Profile, where: str) -> float:
    if not isinstance(profile, Constant):
        raise InvalidFieldError(
            f"{where}: expected a static field (Constant profile), got the time profile {profile!r}"
        )
    return float(profile.value)


@dataclass(frozen=True)
class _HalfPlaneTerm:
    """``V = coef (m·p - o)`` on ``m·p <= o`` (a constant push parallel to m, confined)."""

    coef: float
    normal: np.ndarray
    offset: float


@dataclass(frozen=True)
class _RadialTerm:
    """``V = beta |p - center|``."""

    beta: float
    center: np.ndarray


@dataclass(frozen=True)
class _Terms:
    matrix: np.ndarray
    offset: np.ndarray
    halfplanes: tuple[_HalfPlaneTerm, ...]
    radials: tuple[_RadialTerm, ...]

    @property
    def affine_only(self) -> bool:
        return not self.halfplanes and not self.radials


def _flatten(fld: Field, where: str) -> list[tuple[Field, str]]:
    if isinstance(fld, FieldSum):
        out = []
        for i, sub in enumerate(fld.fields):
            out.extend(_flatten(sub, f"{where}.fields[{i}]"))
        return out
    return [(fld, where)]


def potential_terms(fld: Field) -> _Terms:
    """Split a static potential field into the terms whose potential is known in closed form."""
    if not isinstance(fld, Field):
        raise InvalidFieldError(f"field: expected a Field, got {type(fld).__name__}")
    matrix = np.zeros((2, 2))
    offset = np.zeros(2)
    halfplanes: list[_HalfPlaneTerm] = []
    radials: list[_RadialTerm] = []
    for term, where in _flatten(fld, "field"):
        label = f"{where} ({type(term).__name__})"
        if isinstance(term, UnitRadial):
            gain = _static_gain(term.profile, label)
            if term.region is not None:
                raise InvalidFieldError(
                    f"{label}: a constant-magnitude radial field confined to a region has no potential; "
                    "expected region=None"
                )
            radials.append(_RadialTerm(term.beta * gain, np.asarray(term.center, dtype=float)))
            continue
        if not isinstance(term, AffineField):
            raise InvalidFieldError(
                f"{label}: expected a static potential field (affine, squeeze or UnitRadial), "
                f"got {type(term).__name__}"
            )
        gain = _static_gain(term.profile, label)
        a, b = term.affine()
        a = np.asarray(a, dtype=float) * gain
        b = np.asarray(b, dtype=float) * gain
        scale = max(1.0, float(np.abs(a).max()))
        if term.region is None:
            if abs(a[0, 1] - a[1, 0]) > 1e-12 * scale:
                raise InvalidFieldError(
                    f"{label}: expected a potential field (symmetric A), but A_xy - A_yx = "
                    f"{a[0, 1] - a[1, 0]:.6g}: the field has a curl part and no potential"
                )
            matrix += 0.5 * (a + a.T)
            offset += b
            continue
        planes = term.region.halfplanes()
        if np.abs(a).max() > 0.0 or len(planes) != 1:
            raise InvalidFieldError(
                f"{label}: a confined field has a potential only if it is a constant push confined to "
                f"one half-plane (a squeeze half); got A = {a.tolist()} on a region with "
                f"{len(planes)} bounding lines"
            )
        m, o = planes[0]
        m = np.asarray(m, dtype=float)
        if abs(_cross(b, m)) > 1e-12 * max(1.0, float(np.hypot(*b))):
            raise InvalidFieldError(
                f"{label}: a push confined to a half-plane has a potential only when it is normal to "
                f"the boundary line; got push {b.tolist()} and boundary normal {m.tolist()}"
            )
        halfplanes.append(_HalfPlaneTerm(-float(b @ m), m, float(o)))
    return _Terms(matrix, offset, tuple(halfplanes), tuple(radials))


class PotentialModel:
    """Energy, force and torque of one part in a static potential field, as functions of (c, theta)."""

    def __init__(self, part: Part, terms: _Terms):
        self.part = part
        self.terms = terms
        self.rings_c = [r - part.centroid for r in part.rings_local]
        self.area = part.area
        self.radius = part.radius
        mags = (
            float(np.abs(terms.matrix).max()) * (self.radius + self._reach())
            + float(np.hypot(*terms.offset))
            + sum(abs(h.coef) for h in terms.halfplanes)
            + sum(abs(r.beta) for r in terms.radials)
        )
        self.force_scale = max(mags, 1e-300) * self.area
        self.torque_scale = self.force_scale * self.radius
        self.free = self._free_directions()

    def _reach(self) -> float:
        pts = [np.zeros(2)] + [h.normal * h.offset for h in self.terms.halfplanes]
        pts += [r.center for r in self.terms.radials]
        return float(max(np.hypot(*p) for p in pts))

    def _free_directions(self) -> np.ndarray:
        """Unit translations along which the potential does not change, as rows."""
        rows = [self.terms.matrix[0], self.terms.matrix[1]]
        rows += [h.normal * max(abs(h.coef), 1e-300) for h in self.terms.halfplanes]
        if self.terms.radials:
            rows += [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
        mat = np.asarray(rows)
        _, sv, vt = np.linalg.svd(mat)
        top = float(sv.max()) if sv.size else 0.0
        if top == 0.0:
            return np.eye(2)
        full = np.concatenate([sv, np.zeros(2 - len(sv))]) if len(sv) < 2 else sv
        free = [vt[i] for i in range(2) if full[i] <= 1e-12 * top]
        # a direction, not an orientation: report it with a positive leading component
        return np.asarray([u if (u[0] > 0 or (u[0] == 0 and u[1] > 0)) else -u for u in free])

    def rings_at(self, c: np.ndarray, theta: float) -> list[np.ndarray]:
        rot = rotation_matrix(theta)
        return [r @ rot.T + c for r in self.rings_c]

    def energy(self, c, theta: float) -> float:
        c = np.asarray(c, dtype=float)
        t = self.terms
        jw = self.part.second_moments_world(theta)
        u = -0.5 * float(np.trace(t.matrix @ (jw + self.area * np.outer(c, c)))) - self.area * float(t.offset @ c)
        if t.halfplanes or t.radials:
            rings = self.rings_at(c, theta)
            for h in t.halfplanes:
                raw = _raw_moments(clip_rings_halfplane(rings, h.normal, h.offset), c)
                u += h.coef * (float(h.normal @ (raw[1:3] + raw[0] * c)) - h.offset * raw[0])
            for r in t.radials:
                u += r.beta * radial_integrals(rings, r.center).distance
        return u

    def wrench(self, c, theta: float) -> tuple[np.ndarray, float]:
        """Force (world) and torque about the centroid."""
        c = np.asarray(c, dtype=float)
        t = self.terms
        a = t.matrix
        jw = self.part.second_moments_world(theta)
        force = self.area * (a @ c + t.offset)
        # docs/notes.md, resultants of affine fields, with c_R = c
        torque = a[1, 0] * jw[0, 0] - a[0, 1] * jw[1, 1] + (a[1, 1] - a[0, 0]) * jw[0, 1]
        if t.halfplanes or t.radials:
            rings = self.rings_at(c, theta)
            f, tq = self._halfplane_wrench(rings, c)
            force = force + f
            torque += tq
            for r in t.radials:
                f = -r.beta * radial_integrals(rings, r.center).direction
                force = force + f
                torque += _cross(r.center - c, f)
        return force, float(torque)

    def _halfplane_wrench(self, rings: list[np.ndarray], c: np.ndarray) -> tuple[np.ndarray, float]:
        """Resultant of the confined pushes: each acts on the part clipped at its line."""
        force, torque = np.zeros(2), 0.0
        for h in self.terms.halfplanes:
            raw = _raw_moments(clip_rings_halfplane(rings, h.normal, h.offset), c)
            f = -h.coef * raw[0] * h.normal
            force = force + f
            if raw[0] != 0.0:
                torque += _cross(raw[1:3] / raw[0], f)
        return force, torque

    # -- translational equilibrium ---------------------------------------------------------

    def constrained_basis(self) -> np.ndarray:
        if len(self.free) == 0:
            return np.eye(2)
        if len(self.free) == 2:
            return np.zeros((0, 2))
        u = self.free[0]
        return np.array([[-u[1], u[0]]])

    def translation(self, theta: float, guess: np.ndarray | None) -> np.ndarray | None:
        """The centroid position of translational equilibrium at ``theta``, or None if there is none."""
        basis = self.constrained_basis()
        t = self.terms
        if t.affine_only:
            if len(basis) == 2:
                return np.linalg.solve(t.matrix, -t.offset)
            if len(basis) == 0:
                return np.zeros(2)
            e = basis[0]
            # A e ∥ e when the free direction is a null vector of the symmetric A
            stiffness = float(e @ t.matrix @ e)
            return (-float(e @ t.offset) / stiffness) * e
        if len(basis) == 1:
            return self._solve_line(theta, basis[0], guess)
        return self._solve_plane(theta, guess)

    def _solve_line(self, theta: float, e: np.ndarray, guess) -> np.ndarray | None:
        def g(s: float) -> float:
            return float(self.wrench(s * e, theta)[0] @ e)

        s0 = 0.0 if guess is None else float(np.asarray(guess) @ e)
        step = max(self.radius, 1e-12)
        lo, hi = s0 - step, s0 + step
        g_lo, g_hi = g(lo), g(hi)
        for _ in range(60):
            if g_lo > 0.0 >= g_hi or g_lo >= 0.0 > g_hi:
                break
            if g_lo <= 0.0:
                lo -= step
                g_lo = g(lo)
            if g_hi >= 0.0:
                hi += step
                g_hi = g(hi)
            step *= 2.0
        else:
            return None
        if g_lo == 0.0:
            return lo * e
        if g_hi == 0.0:
            return hi * e
        s = optimize.brentq(g, lo, hi, xtol=1e-14 * max(1.0, abs(lo) + abs(hi)), rtol=1e-15, maxiter=200)
        return s * e

    def _solve_plane(self, theta: float, guess) -> np.ndarray | None:
        x0 = self._initial_guess() if guess is None else np.asarray(guess, dtype=float)
        tol = 1e-13 * self.force_scale
        c = self._newton(theta, x0, tol)
        if c is not None:
            return c

        def fun(x):
            return -self.wrench(x, theta)[0]

        def jac(x):
            return self.translation_hessian(x, theta)

        res = optimize.minimize(lambda x: self.energy(x, theta), x0, jac=fun, method="BFGS",
                                options={"gtol": tol, "maxiter": 100})
        sol = optimize.root(fun, res.x, jac=jac, method="hybr", options={"xtol": 1e-14})
        if np.linalg.norm(fun(sol.x)) <= 1e3 * tol:
            return sol.x
        return None

    def _newton(self, theta: float, x0: np.ndarray, tol: float) -> np.ndarray | None:
        """Damped Newton on F(c) = 0 with the exact translational Hessian; None if it stalls."""
        c = np.array(x0, dtype=float)
        force = self.wrench(c, theta)[0]
        norm = float(np.linalg.norm(force))
        for _ in range(40):
            if norm <= tol:
                return c
            hess = self.translation_hessian(c, theta)
            try:
                step = np.linalg.solve(hess, force)
            except np.linalg.LinAlgError:
                return None
            for _ in range(30):
                trial = c + step
                f_trial = self.wrench(trial, theta)[0]
                n_trial = float(np.linalg.norm(f_trial))
                if n_trial < norm:
                    c, force, norm = trial, f_trial, n_trial
                    break
                step = 0.5 * step
            else:
                return c if norm <= 1e3 * tol else None
        return c if norm <= 1e3 * tol else None

    def _initial_guess(self) -> np.ndarray:
        t = self.terms
        pts = [r.center for r in t.radials] + [h.normal * h.offset for h in t.halfplanes]
        return np.mean(pts, axis=0) if pts else np.zeros(2)

    def translation_hessian(self, c, theta: float) -> np.ndarray:
        """d(-F)/dc: exact for affine and radial terms, by central differences for half-planes."""
        c = np.asarray(c, dtype=float)
        hess = -self.area * self.terms.matrix
        if self.terms.radials:
            rings = self.rings_at(c, theta)
            for r in self.terms.radials:
                # F = -beta D(center - c); dF/dc = beta dD/dq  =>  d(-F)/dc = -beta dD/dq
                hess = hess - r.beta * radial_integrals(rings, r.center).jacobian
        if self.terms.halfplanes:
            delta = 1e-7 * max(self.radius, 1e-12)
            for j in range(2):
                e = np.zeros(2)
                e[j] = delta
                fp = self._halfplane_wrench(self.rings_at(c + e, theta), c + e)[0]
                fm = self._halfplane_wrench(self.rings_at(c - e, theta), c - e)[0]
                hess[:, j] += -(fp - fm) / (2.0 * delta)
        return hess

    def full_hessian(self, c, theta: float) -> np.ndarray:
        """Hessian of U in (cx, cy, theta), central differences of the exact generalized force."""
        c = np.asarray(c, dtype=float)
        dc = 1e-6 * max(self.radius, 1e-12)
        dt = 1e-6
        out = np.empty((3, 3))
        for j, step in enumerate((dc, dc, dt)):
            e = np.zeros(3)
            e[j] = step
            fp, tp = self.wrench(c + e[:2], theta + e[2])
            fm, tm = self.wrench(c - e[:2], theta - e[2])
            out[:, j] = -np.array([*(fp - fm), tp - tm]) / (2.0 * step)
        return 0.5 * (out + out.T)


def _raw_moments(rings: Sequence[np.ndarray], origin: np.ndarray) -> np.ndarray:
    """``[A, ∫x, ∫y]`` of clipped rings, coordinates relative to ``origin``."""
    if not rings:
        return np.zeros(3)
    return sum(ring_moments(r - origin)[:3] for r in rings)


# ----------------------------------------------------------------------------------------------
# Equilibria
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium of a part in a static potential field.

    Attributes
    ----------
    pose : Pose
        ``(x, y, theta)`` of the part's frame, theta in [0, 2 pi). For a neutral continuum, the pose
        at ``theta_range[0]``.
    stability : str
        ``"stable"``, ``"unstable"`` or ``"neutral"``. Stability is judged modulo ``free_directions``.
    energy : float
        Potential energy U at the equilibrium (energy units).
    stiffness : float
        ``d²U*/dtheta²`` of the reduced potential (torque per radian); positive when stable, 0 for a
        neutral record.
    hessian : (3, 3) array
        Hessian of U in ``(cx, cy, theta)`` of the centroid and angle.
    theta_range : (float, float) or None
        For a neutral continuum, the orientations it spans (``(0, 2 pi)`` for all of them).
    free_directions : tuple of (float, float)
        Unit translations along which the potential is constant (the line of a squeeze field).
    """

    pose: Pose
    stability: str
    energy: float
    stiffness: float
    hessian: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((3, 3)))
    theta_range: tuple[float, float] | None = None
    free_directions: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.stability not in STABILITIES:
            raise InvalidFieldError(f"Equilibrium.stability: expected one of {STABILITIES}, got {self.stability!r}")

    @property
    def theta(self) -> float:
        return self.pose.theta


class ReducedTorque:
    """The reduced torque tau(theta) with translational equilibrium solved by continuation."""

    def __init__(self, model: PotentialModel):
        self.model = model
        self.guess: np.ndarray | None = None

    def position(self, theta: float) -> np.ndarray | None:
        c = self.model.translation(theta, self.guess)
        if c is not None:
            self.guess = c
        return c

    def __call__(self, theta: float) -> float:
        c = self.position(theta)
        if c is None:
            return math.nan
        return self.model.wrench(c, theta)[1]


def critical_points(tau: Callable[[float], float], lo: float, hi: float, samples: int,
                     zero_tol: float, neutral_tol: float):
    """Roots of tau on [lo, hi) with the sign of tau just before and after each.

    Returns ``(roots, neutral_runs)``, or ``(None, [])`` when tau is undefined somewhere (no
    translational equilibrium). Roots are ``(theta, before, after)`` with the signs of tau on either
    side (equal signs mark a tangency); runs are stretches where ``|tau| <= neutral_tol``.
    """
    grid = np.linspace(lo, hi, samples + 1)
    values = np.array([tau(float(t)) for t in grid])
    if np.any(~np.isfinite(values)):
        return None, []
    small = np.abs(values) <= neutral_tol
    if small.all():
        return [], [(lo, hi)]
    runs: list[tuple[float, float]] = []
    i = 0
    while i <= samples:
        if small[i]:
            j = i
            while j < samples and small[j + 1]:
                j += 1
            if j - i >= 2:
                runs.append((float(grid[i]), float(grid[j])))
            i = j + 1
        else:
            i += 1
    in_run = np.zeros(samples + 1, dtype=bool)
    for a, b in runs:
        in_run |= (grid >= a) & (grid <= b)

    def sign(v: float) -> float:
        return 0.0 if abs(v) <= zero_tol else math.copysign(1.0, v)

    def value(i: int) -> float:
        # grid values are periodic: grid[samples] is grid[0] one period on
        return float(values[i % samples])

    roots: list[tuple[float, float, float]] = []
    for i in range(samples):
        if in_run[i] or in_run[i + 1]:
            continue
        a, b = float(grid[i]), float(grid[i + 1])
        sa, sb = sign(values[i]), sign(values[i + 1])
        if sa == 0.0:
            roots.append((a, sign(value(i - 1)), sb))
        elif sb != 0.0 and sa != sb:
            roots.append((optimize.brentq(tau, a, b, xtol=1e-14, rtol=1e-15, maxiter=200), sa, sb))
    # a pair of roots (or a tangency) closer than one cell shows as a dip of |tau| with no sign change
    peak = float(np.abs(values).max())
    for i in range(samples):
        v, vp, vn = value(i), value(i - 1), value(i + 1)
        s = sign(v)
        if in_run[i] or s == 0.0 or sign(vp) != s or sign(vn) != s:
            continue
        if not (abs(v) <= abs(vp) and abs(v) <= abs(vn)) or abs(v) > 0.05 * peak:
            continue
        a, b = float(grid[i]) - (grid[1] - grid[0]), float(grid[i]) + (grid[1] - grid[0])
        res = optimize.minimize_scalar(lambda t: s * tau(t), bounds=(a, b), method="bounded",
                                       options={"xatol": 1e-13})
        vmin = float(res.fun)
        if vmin < -zero_tol:
            roots.append((optimize.brentq(tau, a, res.x, xtol=1e-14, rtol=1e-15, maxiter=200), s, -s))
            roots.append((optimize.brentq(tau, res.x, b, xtol=1e-14, rtol=1e-15, maxiter=200), -s, s))
        elif vmin <= zero_tol:
            roots.append((float(res.x), s, s))
    return roots, runs


def _affine_equilibria(part: Part, model: PotentialModel) -> list[Equilibrium]:
    """Closed-form equilibria of an unconfined affine field (the torque is a sinusoid in 2 theta)."""
    t = model.terms
    a = t.matrix
    c = model.translation(0.0, None)
    free = tuple((float(u[0]), float(u[1])) for u in model.free)
    trans_hess = -part.area * a
    basis = model.constrained_basis()
    trans_ok = np.all(np.linalg.eigvalsh(basis @ trans_hess @ basis.T) > 0.0) if len(basis) else True
    j = part.second_moments
    # deviators as complex numbers: J(theta) rotates its deviator by 2 theta
    dj = complex(0.5 * (j[0, 0] - j[1, 1]), j[0, 1])
    da = complex(0.5 * (a[0, 0] - a[1, 1]), a[0, 1])
    amplitude = 2.0 * abs(dj) * abs(da)
    # tau(theta) = -2 Im(D(theta) conj(alpha)) = -amplitude sin(2 theta + phi)
    phi = math.atan2(dj.imag, dj.real) - math.atan2(da.imag, da.real)
    if c is None:
        return []
    if amplitude <= 1e-12 * model.torque_scale:
        pose = part.pose_from_centroid(c, 0.0)
        hess = model.full_hessian(c, 0.0)
        return [Equilibrium(pose, "neutral", model.energy(c, 0.0), 0.0, hess, (0.0, TWO_PI), free)]
    out = []
    for k in range(4):
        theta = angle_in_period((k * math.pi - phi) / 2.0)
        slope = -2.0 * amplitude * math.cos(2.0 * theta + phi)
        stable = slope < 0.0 and trans_ok
        out.append(Equilibrium(
            part.pose_from_centroid(c, theta), "stable" if stable else "unstable",
            model.energy(c, theta), -slope, model.full_hessian(c, theta), None, free,
        ))
    return sorted(out, key=lambda e: e.pose.theta)


def equilibria(part: Part, field: Field, *, samples: int = 360) -> list[Equilibrium]:
    """Every equilibrium pose of ``part`` in a static potential field, with its stability.

    Parameters
    ----------
    part : Part
    field : Field
        A static potential field: :class:`~fieldassembly.physics.fields.Radial`,
        :class:`~fieldassembly.physics.fields.Elliptic`, :class:`~fieldassembly.physics.fields.RadialGravity`,
        :class:`~fieldassembly.physics.fields.Push`, a symmetric :class:`~fieldassembly.physics.fields.Affine`,
        :func:`~fieldassembly.physics.fields.squeeze`, :class:`UnitRadial`, or any
        :class:`~fieldassembly.physics.fields.FieldSum` of these, all with Constant profiles.
    samples : int
        Grid cells over [0, 2 pi) used to bracket the roots of the exact reduced torque (>= 8). Roots
        closer than one cell are still found where the torque dips through zero inside a cell.

    Returns
    -------
    list of Equilibrium
        Sorted by theta in [0, 2 pi). A neutral continuum of orientations is one ``"neutral"`` record
        with ``theta_range``. Empty when the field has no equilibrium (a bare push, or gravity
        stronger than a constant-magnitude radial field).

    Raises
    ------
    InvalidGeometryError
        If ``part`` is not a Part.
    InvalidFieldError
        For a field with a curl part, a time-varying profile, a confined field other than a squeeze
        half, or a field type whose potential is not known (FunctionField, actuator arrays).

    Examples
    --------
    >>> from fieldassembly.physics.fields import Elliptic
    >>> bar = Part([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> [(round(e.pose.theta, 6), e.stability) for e in equilibria(bar, Elliptic(1.0, 2.0))]
    [(0.0, 'stable'), (1.570796, 'unstable'), (3.141593, 'stable'), (4.712389, 'unstable')]
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    if not isinstance(samples, int) or samples < 8:
        raise InvalidFieldError(f"samples: expected an integer >= 8, got {samples!r}")
    model = PotentialModel(part, potential_terms(field))
    for u in model.free:
        # a constant force along a direction nothing else resists: the part runs away
        if abs(float(u @ model.terms.offset)) > 1e-12 * model.force_scale / part.area:
            return []
    if len(model.free) == 2:
        raise InvalidFieldError("field: expected a field that exerts some force, got one that is zero everywhere")
    if model.terms.affine_only:
        return _affine_equilibria(part, model)
    return _numeric_equilibria(part, model, samples)


def _numeric_equilibria(part: Part, model: PotentialModel, samples: int) -> list[Equilibrium]:
    reduced = ReducedTorque(model)
    if reduced.position(0.0) is None:
        return []
    roots, runs = critical_points(reduced, 0.0, TWO_PI, samples, 1e-13 * model.torque_scale,
                                   1e-10 * model.torque_scale)
    if roots is None:
        return []
    free = tuple((float(u[0]), float(u[1])) for u in model.free)
    basis = model.constrained_basis()
    out: list[Equilibrium] = []
    for lo, hi in runs:
        c = reduced.position(lo)
        out.append(Equilibrium(part.pose_from_centroid(c, angle_in_period(lo)), "neutral", model.energy(c, lo), 0.0,
                               model.full_hessian(c, lo), (lo, hi), free))
    seen: list[float] = []
    for theta, before, after in roots:
        theta_w = angle_in_period(theta)
        if any(abs(math.remainder(theta_w - s, TWO_PI)) < 1e-9 for s in seen):
            continue
        seen.append(theta_w)
        c = reduced.position(theta)
        step = 1e-6
        slope = (reduced(theta + step) - reduced(theta - step)) / (2.0 * step)
        reduced.position(theta)
        trans = basis @ model.translation_hessian(c, theta) @ basis.T if len(basis) else np.zeros((0, 0))
        trans_ok = bool(np.all(np.linalg.eigvalsh(trans) > 0.0)) if trans.size else True
        stable = before > 0.0 and after < 0.0 and trans_ok
        out.append(Equilibrium(part.pose_from_centroid(c, theta_w), "stable" if stable else "unstable",
                               model.energy(c, theta), -slope, model.full_hessian(c, theta), None, free))
    return sorted(out, key=lambda e: e.pose.theta)


# ----------------------------------------------------------------------------------------------
# Orientation landscape (for the figure)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OrientationLandscape:
    """Reduced torque and potential of a part against its orientation in one field.

    Attributes
    ----------
    name : str
        Label of the field.
    thetas : (N,) array
        Orientations of the part's frame, radians.
    torque : (N,) array
        ``tau(theta)``: torque about the centroid with the part in translational equilibrium (for a
        potential field) or with its centroid at ``centroid`` (for any other field).
    energy : (N,) array or None
        Reduced potential ``U*(theta)`` for a potential field; None for a field without potential
        (the curl field).
    equilibria : tuple of Equilibrium
        The exact equilibria (empty for a field without potential).
    """

    name: str
    thetas: np.ndarray
    torque: np.ndarray
    energy: np.ndarray | None
    equilibria: tuple[Equilibrium, ...]


def orientation_landscape(part: Part, field: Field, *, name: str | None = None, samples: int = 361,
                          centroid=(0.0, 0.0), time: float = 0.0) -> OrientationLandscape:
    """Torque (and potential, where there is one) of ``part`` against orientation in ``field``.

    Parameters
    ----------
    part : Part
    field : Field
        Any field. For a static potential field the part sits in translational equilibrium at each
        orientation and the equilibria are found exactly (:func:`equilibria`); any other field is
        evaluated with the part's centroid at ``centroid`` and at ``time``.
    name : str, optional
        Label; defaults to the field's class name.
    samples : int
        Number of orientations on [0, 2 pi], >= 3.

    Returns
    -------
    OrientationLandscape
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    if not isinstance(samples, int) or samples < 3:
        raise InvalidFieldError(f"samples: expected an integer >= 3, got {samples!r}")
    label = name or type(field).__name__
    thetas = np.linspace(0.0, TWO_PI, samples)
    try:
        terms = potential_terms(field)
    except InvalidFieldError:
        terms = None
    if terms is None:
        if not isinstance(field, Field):
            raise InvalidFieldError(f"field: expected a Field, got {type(field).__name__}")
        c = pair(centroid, "centroid", InvalidGeometryError)
        time = number(time, "time")
        torque = np.array([field.wrench(part, part.pose_from_centroid(c, t), time).torque for t in thetas])
        return OrientationLandscape(label, thetas, torque, None, ())
    model = PotentialModel(part, terms)
    reduced = ReducedTorque(model)
    torque = np.empty(samples)
    energy = np.empty(samples)
    for i, t in enumerate(thetas):
        c = reduced.position(float(t))
        if c is None:
            torque[i] = energy[i] = math.nan
            continue
        torque[i] = model.wrench(c, float(t))[1]
        energy[i] = model.energy(c, float(t))
    return OrientationLandscape(label, thetas, torque, energy, tuple(equilibria(part, field)))


def default_landscape_fields(*, gravity_ratio: float = 0.2) -> dict[str, Field]:
    """The four fields the paper compares, each centered on the world origin.

    A curl (beta = 1), a unit squeeze along the x axis, an elliptic field ``(-x, -2 y)`` and a
    constant-magnitude radial field (beta = 1) plus gravity ``gravity_ratio`` pointing down.
    """
    return {
        "curl": Curl(1.0),
        "squeeze": squeeze(0.0),
        "elliptic": Affine(np.diag([-1.0, -2.0])),
        "radial + gravity": UnitRadial(1.0) + Push(gravity_ratio, -math.pi / 2.0),
    }
