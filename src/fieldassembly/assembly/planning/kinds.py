"""Field kinds: what one half plane's field is during a stage, as objects.

Conventions: ``docs/conventions.md`` (its table lists every kind). A field kind owns

* its **typed parameters**, validated once at construction (floats, or ``(N,)`` arrays of per-trial
  values in a Monte Carlo batch);
* its **exact field** (:meth:`FieldKind.field`), which the exact and contact engines integrate;
* its **closed-form response** for a part wholly inside the region where it acts
  (:meth:`FieldKind.translation`, :meth:`FieldKind.angle_response`, :meth:`FieldKind.samples`), which
  the batch engine evaluates for many trials at once; a kind without one returns None and its trials
  run on the exact engine;
* its **active window** (:meth:`FieldKind.side_dependent`, :meth:`FieldKind.end`): when a part over the
  dividing line would feel a partial, half-plane-dependent resultant;
* its **Monte Carlo perturbation** (:meth:`FieldKind.perturbed`): the gains of the trial's array;
* its **viewer overlay** (:meth:`FieldKind.overlay`): the field the page draws;
* its **time scales** (:meth:`FieldKind.rates`), for the planner's simulation budget;
* its **report** (:attr:`FieldKind.name`, :attr:`FieldKind.parameters`).

The planner, the execution, the batch engine, the sampling of Monte Carlo trials and the viewer call
these methods and never dispatch on a name. Adding a kind is one subclass (it registers its label) and
its test. :meth:`FieldKind.from_parameters` rebuilds a kind from its label and report parameters; an
unknown label is a :class:`~fieldassembly.errors.PlanningError`.

The closed forms are those of the paper: the radial field's damped oscillator (eq. 8, corrected in
NOTES.md), the fade-out push (eqs. 16–17) and curl (eqs. 11–15) responses, and free decay. A radial field
or a push exerts no torque on a part wholly inside it (eq. 10), so only the curl turns a part; a curl
about an off-centre part adds a translation drift ``F = beta S g(t) rot90(c - o)`` (NOTES.md), integrated
during its short active phase.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from fieldassembly.errors import PlanningError
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.profiles import Constant, FadeOut
from fieldassembly.geometry.pose import wrap_angles
from fieldassembly.physics.fields.regions import ConvexRegion, Region

__all__ = [
    "FieldKind",
    "NoField",
    "RadialKind",
    "CurlKind",
    "PushKind",
    "DockKind",
    "Dock",
    "RadialHold",
    "FieldGains",
    "Motion",
    "dock_field",
    "RK_STEPS",
    "ActuatedKind",
    "Corridor",
    "CorridorKind",
]

RK_STEPS = 256
"""Classical RK4 steps over a curl's active phase (the off-centre drift, vectorized over trials)."""

Value = float | np.ndarray
"""A parameter: one float, or an (N,) array of per-trial values."""


class Motion(NamedTuple):
    """A part's closed-form motion at sample times: ``t`` (N, M), centroid ``c`` and velocity ``v`` (N, M, 2),
    angle ``th`` and rate ``om`` (N, M)."""

    t: np.ndarray
    c: np.ndarray
    v: np.ndarray
    th: np.ndarray
    om: np.ndarray


@dataclass(frozen=True, eq=False)
class FieldGains:
    """Relative gains of a trial's array (the field applies ``gain`` times what the plan asks), (N,) or float."""

    radial: Value = 1.0
    curl: Value = 1.0
    push: Value = 1.0
    push_angle: Value = 0.0
    """The array's error in the direction of every push (rad), added to the commanded angle."""
    trial_fields: ClassVar[tuple[str, ...]] = ("radial", "curl", "push", "push_angle")


def _value(value, where: str, positive: bool = False, nonnegative: bool = False) -> Value:
    """A finite float or a 1-D array of finite floats (the check of every kind's parameter)."""
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or not np.all(np.isfinite(value)):
            raise PlanningError(f"{where}: expected a finite number or a 1-D array of them, got shape {value.shape}")
        arr = value.astype(float, copy=False)
        bad = (arr <= 0) if positive else (arr < 0) if nonnegative else None
        if bad is not None and np.any(bad):
            raise PlanningError(f"{where}: expected values {'> 0' if positive else '>= 0'}, got {arr[bad][0]!r}")
        return arr
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PlanningError(f"{where}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0):
        need = "> 0" if positive else ">= 0" if nonnegative else "finite"
        raise PlanningError(f"{where}: expected a number {need}, got {value!r}")
    return v


def _point(value, where: str) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise PlanningError(f"{where}: expected a point [x, y] of finite numbers, got {value!r}")
    return float(arr[0]), float(arr[1])


def _points(value, where: str):
    """A point [x, y] (a tuple), or an (N, 2) array of one point per trial."""
    if isinstance(value, np.ndarray) and value.ndim == 2:
        if value.shape[1] != 2 or not np.all(np.isfinite(value)):
            raise PlanningError(f"{where}: expected (N, 2) finite points, got shape {value.shape}")
        return value.astype(float, copy=False)
    return _point(value, where)


def _col(value) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    return value[:, None] if value.ndim == 1 else value


def _scalar(value: Value, where: str) -> float:
    if isinstance(value, np.ndarray):
        raise PlanningError(f"{where}: the exact field needs one trial's values; take a row first")
    return float(value)


def _take(value, rows):
    """``value`` for some trials: per-trial arrays indexed along their first axis, parts with their own
    ``trial_fields`` recursed into, anything else (shared by every trial) as it is."""
    if isinstance(value, np.ndarray):
        return value[rows]
    names = getattr(value, "trial_fields", None)
    if names is None:
        return value
    return dataclasses.replace(value, **{name: _take(getattr(value, name), rows) for name in names
                                         if getattr(value, name) is not None})


def _blend(a, b, mask: np.ndarray):
    """``b`` where ``mask`` (per trial) and ``a`` elsewhere, field by field along ``trial_fields``."""
    if a is None or b is None:
        if a is not None or b is not None:
            raise PlanningError("blend: a kind's optional part is present in one stage and not in the other")
        return None
    names = getattr(a, "trial_fields", None)
    if names is None:
        va, vb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        m = mask.reshape(mask.shape + (1,) * max(va.ndim - 1, vb.ndim - 1, 0))
        return np.where(m, vb, va)
    if type(a) is not type(b):
        raise PlanningError(f"blend: expected two kinds of the same type, got {type(a).__name__} and "
                            f"{type(b).__name__}")
    return dataclasses.replace(a, **{name: _blend(getattr(a, name), getattr(b, name), mask) for name in names})


def _plain(value):
    """JSON-ready parameter values (numpy to lists and floats)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# ----------------------------------------------------------------------------------------------
# the closed forms shared by the kinds
# ----------------------------------------------------------------------------------------------


def _radial_translation(c0, v0, a, rho: float, t, beta, center):
    """The damped oscillator of each axis about ``center`` (eq. 8, corrected in NOTES.md)."""
    a2 = a[:, None]
    o = np.asarray(center, dtype=float)
    w_sq = _col(beta) / rho
    out_c, out_v = [], []
    for axis in (0, 1):
        # one centre for every trial, or one per trial ((N, 2): a re-aimed dock)
        o_axis = o[axis] if o.ndim == 1 else o[:, axis]
        x, v = cf.oscillator_response((c0[:, axis] - o_axis)[:, None], v0[:, axis][:, None], a2, w_sq, t)
        out_c.append(x + (o_axis if o.ndim == 1 else o_axis[:, None]))
        out_v.append(v)
    return np.stack(out_c, -1), np.stack(out_v, -1)


def _decay_translation(c0, v0, a, t):
    disp0, vel0 = cf.decay_response(v0[:, None, :], a[:, None][..., None], t[..., None])
    return c0[:, None, :] + disp0, vel0


def _switch_to_radial(before, c0, v0, a, rho: float, t, t_switch, beta, center):
    """``before``'s motion until ``t_switch``, then a radial field's oscillator from the state there."""
    ts = _col(t_switch) if np.ndim(t_switch) else t_switch
    c_b, v_b = before(c0, v0, a, rho, np.minimum(t, ts))
    switch = np.broadcast_to(ts, (len(a), 1)) if np.ndim(t_switch) else np.full((len(a), 1), t_switch)
    c_sw, v_sw = before(c0, v0, a, rho, switch)
    c_r, v_r = _radial_translation(c_sw[:, 0], v_sw[:, 0], a, rho, np.maximum(t - ts, 0.0), beta, center)
    after = (t > ts)[..., None]
    return np.where(after, c_r, c_b), np.where(after, v_r, v_b)


# ----------------------------------------------------------------------------------------------
# the base class
# ----------------------------------------------------------------------------------------------


class FieldKind(ABC):
    """One half plane's field during a stage (see the module docstring).

    Subclasses are frozen dataclasses; they set :attr:`label` (or override it as a property) and implement
    :meth:`field`, :meth:`parameters` and :meth:`from_parameters`' counterpart ``_from_parameters``.
    """

    label: ClassVar[str] = ""
    labels: ClassVar[tuple[str, ...]] = ()
    trial_fields: ClassVar[tuple[str, ...]] = ()
    """The parameters that may hold per-trial values (arrays whose first axis is the trial)."""
    _registry: ClassVar[dict[str, type]] = {}

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        for label in cls.labels or ((cls.label,) if cls.label else ()):
            FieldKind._registry[label] = cls

    # -- the exact field ---------------------------------------------------------------------

    @abstractmethod
    def field(self) -> Field | None:
        """The field in the world frame, not yet confined to its half plane (None: no field)."""

    def build(self, region: Region) -> Field | None:
        """The field confined to ``region`` (the half plane), or None."""
        fld = self.field()
        return None if fld is None else fld.within(region)

    def overlay(self, region: Region) -> Field | None:
        """What the viewer draws for this half plane: the confined field (its affine terms)."""
        return self.build(region)

    # -- the report ----------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The kind's words in tables and reports (``"radial"``, ``"push + dock"``, ...)."""
        return self.label

    def __str__(self) -> str:
        return self.name

    @property
    @abstractmethod
    def parameters(self) -> dict:
        """The magnitudes and placement, JSON-ready (report.json's ``fields``)."""

    @classmethod
    def from_parameters(cls, label: str, parameters: dict) -> "FieldKind":
        """Rebuild a kind from its label and :attr:`parameters`.

        Raises
        ------
        PlanningError
            For an unknown label (the message lists the known ones) or a missing parameter.
        """
        kind = FieldKind._registry.get(label)
        if kind is None:
            raise PlanningError(f"field kind: expected one of {', '.join(sorted(FieldKind._registry))}, got "
                                f"{label!r}")
        try:
            return kind._from_parameters(label, dict(parameters))
        except KeyError as exc:
            raise PlanningError(f"field kind {label!r}: missing parameter {exc.args[0]!r}") from None

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "FieldKind":
        raise PlanningError(f"field kind {label!r} cannot be rebuilt from its parameters")

    # -- timing --------------------------------------------------------------------------------

    @property
    def active_end(self) -> float:
        """When the kind's dynamic (fade-out) part ends, on the stage clock; 0 for a static kind."""
        return 0.0

    def end(self) -> float:
        """When the field is off for good, on the stage clock (inf for a static field, 0 for none)."""
        return math.inf

    def side_dependent(self, t: np.ndarray) -> np.ndarray:
        """Where a part over the dividing line would feel a half-plane-dependent (partial) resultant."""
        return np.ones(np.shape(t), dtype=bool)

    def remaining(self, duration, a: float, rho: float) -> np.ndarray | None:
        """The motion still to come after ``duration`` of a part that started at rest, at gain 1: (N, 3) or (3,)
        ``(dx, dy, dtheta)``, or None for none. A fade-out curl or push is over by then but the part still coasts
        (eq. 12's free decay): the closed loop adds this to a sensing taken at the stage's end."""
        return None

    def moves(self) -> np.ndarray | bool:
        """Whether the kind is meant to move a part that rests where the plan put it (per trial): a centering,
        a turn or a push does; no field or a hold does not. The closed loop averages the sensings of a part
        since its last move."""
        return True

    def rates(self, density: float) -> dict[str, float]:
        """The rates (1/time) of the dynamics this kind adds, for the planner's simulation budget."""
        return {}

    # -- Monte Carlo ---------------------------------------------------------------------------

    def perturbed(self, gains: FieldGains) -> "FieldKind":
        """The kind an array with these gains applies (the default: no magnitude to scale)."""
        return self

    def take(self, rows) -> "FieldKind":
        """The kind of some trials of a batch (an index or an index array into the per-trial values)."""
        return _take(self, rows)

    def blend(self, other: "FieldKind", mask: np.ndarray) -> "FieldKind":
        """``other``'s values for the trials where ``mask`` holds, this kind's elsewhere (the same type)."""
        return _blend(self, other, np.asarray(mask, dtype=bool))

    # -- closed forms --------------------------------------------------------------------------

    def translation(self, c0: np.ndarray, v0: np.ndarray, a: np.ndarray, rho: float, t: np.ndarray):
        """Centroid (N, M, 2) and velocity at times ``t`` (N, M) from ``(c0, v0)`` (N, 2), or None.

        ``a`` is the (N,) damping rate k/rho of each trial. The part lies wholly inside the region where
        the kind acts (the batch engine checks that, or hands the trial to the exact engine).
        """
        return _decay_translation(c0, v0, a, t)

    def angle_response(self, th0: np.ndarray, om0: np.ndarray, a: np.ndarray, rho: float, t: np.ndarray):
        """Angle and rate (N, M) at times ``t`` from ``(th0, om0)``: free decay (no torque, eq. 10)."""
        d0, r0 = cf.decay_response(om0[:, None], a[:, None], t)
        return th0[:, None] + d0, r0

    def samples(self, c0, v0, th0, om0, a, rho: float, duration: np.ndarray, count: int) -> Motion | None:
        """The motion at ``count`` samples over each trial's ``duration`` (N,); None without a closed form."""
        t = duration[:, None] * np.linspace(0.0, 1.0, count)[None, :]
        moved = self.translation(c0, v0, a, rho, t)
        if moved is None:
            return None
        th, om = self.angle_response(th0, om0, a, rho, t)
        return Motion(t, moved[0], moved[1], th, om)

    def closed_form_exits(self, motion: Motion, other: Motion, context: dict) -> tuple[np.ndarray, Value] | None:
        """Where this kind's closed form may stop holding because of the other part: ``(mask, since)``, or None.

        ``mask`` (N, M) marks the samples where it may not hold; ``since`` is the stage time from which the
        condition applies (a trial that gets there hands over to the exact engine at the sample before). The
        batch engine asks the inserting part's kind in the final push (``context``: the plan's ``targets``,
        the parts' ``radius`` and ``other_radius``, and ``other_target_centroid``).
        """
        return None


# ----------------------------------------------------------------------------------------------
# the built-in kinds
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class NoField(FieldKind):
    """No field: the half plane is switched off (free damped motion)."""

    label: ClassVar[str] = "none"

    def field(self) -> None:
        return None

    @property
    def parameters(self) -> dict:
        return {}

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "NoField":
        return cls()

    def end(self) -> float:
        return 0.0

    def side_dependent(self, t):
        return np.zeros(np.shape(t), dtype=bool)

    def moves(self):
        return False


@dataclass(frozen=True, eq=False)
class RadialKind(FieldKind):
    """A static radial field ``-beta_r (p - center)`` (eq. 6): centering, or a hold (``hold=True``)."""

    beta_r: Value
    center: tuple[float, float]
    hold: bool = False
    labels: ClassVar[tuple[str, ...]] = ("radial", "radial hold")
    trial_fields: ClassVar[tuple[str, ...]] = ("beta_r",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta_r", _value(self.beta_r, "radial.beta_r", positive=True))
        object.__setattr__(self, "center", _point(self.center, "radial.center"))

    @property
    def name(self) -> str:
        return "radial hold" if self.hold else "radial"

    def field(self) -> Field:
        return Radial(_scalar(self.beta_r, "radial.beta_r"), tuple(self.center))

    @property
    def parameters(self) -> dict:
        return {"beta_r": _plain(self.beta_r), "center": list(self.center)}

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "RadialKind":
        return cls(p["beta_r"], p["center"], hold=label == "radial hold")

    def rates(self, density: float) -> dict[str, float]:
        return {"sqrt(beta_r/rho)": math.sqrt(float(np.max(np.abs(self.beta_r))) / density)}

    def perturbed(self, gains: FieldGains) -> "RadialKind":
        return dataclasses.replace(self, beta_r=self.beta_r * gains.radial)

    def moves(self):
        return not self.hold

    def translation(self, c0, v0, a, rho, t):
        return _radial_translation(c0, v0, a, rho, t, self.beta_r, self.center)


@dataclass(frozen=True, eq=False)
class CurlKind(FieldKind):
    """A dynamic curl ``beta g(t/tau) rot90(p - center)`` (eq. 11), turning a part by ``turn`` (eq. 15).

    With ``hold_beta_r`` the centering radial field stays on as a hold (it exerts no torque, eq. 10, and
    damps the drift of an off-centre part): the kind ``"curl + radial hold"``.
    """

    beta: Value
    turn: Value
    tau: float
    center: tuple[float, float]
    hold_beta_r: Value | None = None
    labels: ClassVar[tuple[str, ...]] = ("curl", "curl + radial hold")
    trial_fields: ClassVar[tuple[str, ...]] = ("beta", "turn", "hold_beta_r")

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", _value(self.beta, "curl.beta"))
        object.__setattr__(self, "turn", _value(self.turn, "curl.turn"))
        object.__setattr__(self, "tau", _value(self.tau, "curl.tau", positive=True))
        object.__setattr__(self, "center", _point(self.center, "curl.center"))
        if self.hold_beta_r is not None:
            object.__setattr__(self, "hold_beta_r", _value(self.hold_beta_r, "curl.beta_r", positive=True))

    @property
    def name(self) -> str:
        return "curl" if self.hold_beta_r is None else "curl + radial hold"

    def field(self) -> Field:
        fld = Curl(_scalar(self.beta, "curl.beta"), tuple(self.center), profile=FadeOut(tau=float(self.tau)))
        if self.hold_beta_r is not None:
            fld = fld + Radial(_scalar(self.hold_beta_r, "curl.beta_r"), tuple(self.center))
        return fld

    @property
    def parameters(self) -> dict:
        out = {"beta": _plain(self.beta), "turn": _plain(self.turn), "tau": self.tau, "center": list(self.center)}
        if self.hold_beta_r is not None:
            out["beta_r"] = _plain(self.hold_beta_r)
        return out

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "CurlKind":
        return cls(p["beta"], p["turn"], p["tau"], p["center"], p["beta_r"] if label == "curl + radial hold" else None)

    @property
    def active_end(self) -> float:
        """The end of the curl's active phase, ``tau pi / 2``."""
        return float(self.tau) * math.pi / 2

    def end(self) -> float:
        return math.inf if self.hold_beta_r is not None else self.active_end

    def side_dependent(self, t):
        if self.hold_beta_r is not None:
            return np.ones(np.shape(t), dtype=bool)
        return np.asarray(t) <= self.active_end

    def rates(self, density: float) -> dict[str, float]:
        out = {}
        if self.hold_beta_r is not None:
            out["sqrt(beta_r/rho)"] = math.sqrt(float(np.max(np.abs(self.hold_beta_r))) / density)
        out["sqrt(beta/rho)"] = math.sqrt(float(np.max(np.abs(self.beta))) / density)
        out["1/tau"] = 1.0 / self.tau
        return out

    def moves(self):
        return np.asarray(self.beta) != 0

    def remaining(self, duration, a: float, rho: float):
        if self.hold_beta_r is None and np.all(np.asarray(self.beta) == 0):
            return None
        # the share of eq. 15's turn done by then does not depend on the gain: (displacement / total) of eq. 12
        done, _ = cf.fadeout_response(1.0, a, self.tau, duration)
        total = self.tau * (math.pi / 2 - 1.0) / a
        turn = np.asarray(self.turn, dtype=float) * (1.0 - done / total)
        return np.stack([np.zeros_like(turn), np.zeros_like(turn), turn], axis=-1)

    def perturbed(self, gains: FieldGains) -> "CurlKind":
        hold = None if self.hold_beta_r is None else self.hold_beta_r * gains.radial
        return dataclasses.replace(self, beta=self.beta * gains.curl, hold_beta_r=hold)

    def angle_response(self, th0, om0, a, rho, t):
        th, om = super().angle_response(th0, om0, a, rho, t)
        disp, rate = cf.fadeout_response(_col(self.beta) / rho, a[:, None], self.tau, t)
        return th + disp, om + rate

    def translation(self, c0, v0, a, rho, t):
        """No closed form at arbitrary times: the off-centre drift is integrated (:meth:`samples`)."""
        return None

    def samples(self, c0, v0, th0, om0, a, rho, duration, count):
        """The off-centre drift through the active phase (RK4, :data:`RK_STEPS` steps), then the oscillator.

        With the offset as a complex number ``z = (x - ox) + i (y - oy)``:
        ``z'' = -a z' - (beta_r/rho) z + i (beta g(t)/rho) z`` (the drift of NOTES.md). The last sample is the
        stage end.
        """
        o = np.asarray(self.center, dtype=float)
        beta = np.asarray(self.beta, dtype=float) * np.ones_like(a)
        w_sq = (np.asarray(self.hold_beta_r, dtype=float) * np.ones_like(a) / rho) if self.hold_beta_r is not None \
            else np.zeros_like(a)
        tau = float(self.tau)
        t_active = np.minimum(duration, tau * math.pi / 2)
        h = t_active / RK_STEPS
        z = (c0[:, 0] - o[0]) + 1j * (c0[:, 1] - o[1])
        u = v0[:, 0] + 1j * v0[:, 1]
        coef = 1j * beta / rho

        def accel(s, z_, u_):
            g = 1.0 - np.sin(np.clip(s / tau, 0.0, math.pi / 2))
            return -a * u_ - w_sq * z_ + coef * g * z_

        keep = max(1, RK_STEPS // 64)
        times, zs, us = [np.zeros_like(a)], [z.copy()], [u.copy()]
        s = np.zeros_like(a)
        for step in range(RK_STEPS):
            k1z, k1u = u, accel(s, z, u)
            k2z, k2u = u + 0.5 * h * k1u, accel(s + 0.5 * h, z + 0.5 * h * k1z, u + 0.5 * h * k1u)
            k3z, k3u = u + 0.5 * h * k2u, accel(s + 0.5 * h, z + 0.5 * h * k2z, u + 0.5 * h * k2u)
            k4z, k4u = u + h * k3u, accel(s + h, z + h * k3z, u + h * k3u)
            z = z + h / 6.0 * (k1z + 2 * k2z + 2 * k3z + k4z)
            u = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
            s = s + h
            if (step + 1) % keep == 0:
                times.append(s.copy())
                zs.append(z.copy())
                us.append(u.copy())
        rest = np.maximum(duration - t_active, 0.0)
        t_after = rest[:, None] * np.linspace(0.0, 1.0, count)[None, 1:]
        xr, vr = cf.oscillator_response(z.real[:, None], u.real[:, None], a[:, None], w_sq[:, None], t_after)
        xi, vi = cf.oscillator_response(z.imag[:, None], u.imag[:, None], a[:, None], w_sq[:, None], t_after)
        t_all = np.concatenate([np.stack(times, -1), t_active[:, None] + t_after], axis=1)
        z_all = np.concatenate([np.stack(zs, -1), xr + 1j * xi], axis=1)
        u_all = np.concatenate([np.stack(us, -1), vr + 1j * vi], axis=1)
        c_s = np.stack([z_all.real + o[0], z_all.imag + o[1]], axis=-1)
        v_s = np.stack([u_all.real, u_all.imag], axis=-1)
        th, om = self.angle_response(th0, om0, a, rho, t_all)
        return Motion(t_all, c_s, v_s, th, om)


@dataclass(frozen=True, eq=False)
class RadialHold:
    """A radial field switched on at ``start`` of a push stage (the alignment hold of an asymmetric pair)."""

    beta_r: Value
    center: tuple[float, float]
    start: float
    trial_fields: ClassVar[tuple[str, ...]] = ("beta_r",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta_r", _value(self.beta_r, "hold.beta_r", positive=True))
        object.__setattr__(self, "center", _point(self.center, "hold.center"))
        object.__setattr__(self, "start", _value(self.start, "hold.start", nonnegative=True))

    def field(self) -> Field:
        return Radial(_scalar(self.beta_r, "hold.beta_r"), tuple(self.center), profile=Constant(start=float(self.start)))


@dataclass(frozen=True, eq=False)
class Dock:
    """The seating dock (:mod:`fieldassembly.assembly.planning.seating`): a radial field ``-beta (p - center)``
    from ``start`` on, confined to P1's corridor (convex pieces, world frame); ``pad`` and ``clearance`` are
    the corridor's reach beyond P1's swept area and its distance from P2."""

    beta: Value
    center: tuple[float, float]
    start: Value
    corridor: tuple
    pad: float
    clearance: float
    trial_fields: ClassVar[tuple[str, ...]] = ("beta", "start", "center")

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", _value(self.beta, "dock.beta_dock", positive=True))
        object.__setattr__(self, "center", _points(self.center, "dock.dock_center"))
        object.__setattr__(self, "start", _value(self.start, "dock.dock_start", nonnegative=True))
        rings = tuple(np.asarray(r, dtype=float) for r in self.corridor)
        if not rings or any(r.ndim != 2 or r.shape[1] != 2 or len(r) < 3 for r in rings):
            raise PlanningError("dock.corridor: expected one or more convex polygons [[x, y], ...]")
        object.__setattr__(self, "corridor", rings)
        object.__setattr__(self, "pad", _value(self.pad, "dock.pad", nonnegative=True))
        object.__setattr__(self, "clearance", _value(self.clearance, "dock.clearance", nonnegative=True))

    def field(self) -> Field:
        return dock_field(_scalar(self.beta, "dock.beta_dock"), self.center, _scalar(self.start, "dock.dock_start"),
                          self.corridor)

    @property
    def parameters(self) -> dict:
        return {"beta_dock": _plain(self.beta), "dock_center": _plain(self.center), "dock_start": _plain(self.start),
                "corridor": [r.tolist() for r in self.corridor], "pad": self.pad, "clearance": self.clearance}

    @classmethod
    def from_parameters(cls, p: dict) -> "Dock":
        return cls(p["beta_dock"], p["dock_center"], p["dock_start"], p["corridor"], p["pad"], p["clearance"])


def dock_field(beta: float, center, start: float, corridor) -> Field:
    """The seating dock: the radial field ``-beta (p - center)`` (eq. 6) from ``start`` on, inside the corridor.

    ``corridor`` is a list of convex polygons (world frame) with disjoint interiors; on a part wholly
    inside their union the field is an ordinary radial field (:mod:`fieldassembly.assembly.planning.seating`).
    """
    pieces = [Radial(beta, tuple(center), profile=Constant(start=float(start))).within(ConvexRegion(ring))
              for ring in corridor]
    if not pieces:
        raise PlanningError("dock: the corridor has no pieces")
    return pieces[0] if len(pieces) == 1 else FieldSum(tuple(pieces))


@dataclass(frozen=True, eq=False)
class PushKind(FieldKind):
    """A dynamic push ``gamma g(t/tau) n(angle)`` (eq. 16) planned to slide a part by ``distance`` (eq. 17).

    With ``hold`` a radial field switches on when the push is over (``"push + radial hold"``, the
    alignment hold); with ``dock`` the seating dock presses P1 home (``"push + dock"``).
    """

    gamma: Value
    angle: Value
    distance: Value
    tau: float
    hold: RadialHold | None = None
    dock: Dock | None = None
    labels: ClassVar[tuple[str, ...]] = ("push", "push + radial hold", "push + dock")
    trial_fields: ClassVar[tuple[str, ...]] = ("gamma", "angle", "distance", "hold", "dock")

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", _value(self.gamma, "push.gamma", nonnegative=True))
        object.__setattr__(self, "angle", _value(self.angle, "push.angle"))
        object.__setattr__(self, "distance", _value(self.distance, "push.distance", nonnegative=True))
        object.__setattr__(self, "tau", _value(self.tau, "push.tau", positive=True))
        if self.hold is not None and self.dock is not None:
            raise PlanningError("push: a push has a radial hold or a dock, not both")

    @property
    def name(self) -> str:
        return "push + radial hold" if self.hold is not None else "push + dock" if self.dock is not None else "push"

    def field(self) -> Field:
        fld = Push(_scalar(self.gamma, "push.gamma"), _scalar(self.angle, "push.angle"),
                   profile=FadeOut(tau=float(self.tau)))
        if self.hold is not None:
            fld = fld + self.hold.field()
        if self.dock is not None:
            fld = fld + self.dock.field()
        return fld

    @property
    def parameters(self) -> dict:
        out = {"gamma": _plain(self.gamma), "angle": _plain(self.angle), "distance": _plain(self.distance),
               "tau": self.tau}
        if self.hold is not None:
            out.update({"beta_r": _plain(self.hold.beta_r), "center": list(self.hold.center),
                        "hold_start": self.hold.start})
        if self.dock is not None:
            out.update(self.dock.parameters)
        return out

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "PushKind":
        hold = RadialHold(p["beta_r"], p["center"], p["hold_start"]) if label == "push + radial hold" else None
        dock = Dock.from_parameters(p) if label == "push + dock" else None
        return cls(p["gamma"], p["angle"], p["distance"], p["tau"], hold, dock)

    @property
    def active_end(self) -> float:
        """The end of the push's active phase, ``tau pi / 2``."""
        return float(self.tau) * math.pi / 2

    def end(self) -> float:
        return math.inf if (self.hold is not None or self.dock is not None) else self.active_end

    def side_dependent(self, t):
        if self.hold is not None:
            return np.ones(np.shape(t), dtype=bool)
        # the dock is the same field on both sides of the dividing line (the corridor's radial field), and a push of
        # zero (a dock alone) depends on no side at all
        active = np.asarray(t) <= self.active_end
        gamma = np.asarray(self.gamma)
        if gamma.ndim:
            return active & (gamma != 0)[:, None]
        return active if gamma != 0 else np.zeros(np.shape(t), dtype=bool)

    def rates(self, density: float) -> dict[str, float]:
        out = {}
        if self.hold is not None:
            out["sqrt(beta_r/rho)"] = math.sqrt(float(np.max(np.abs(self.hold.beta_r))) / density)
        out["1/tau"] = 1.0 / self.tau
        return out

    def perturbed(self, gains: FieldGains) -> "PushKind":
        hold = None if self.hold is None else dataclasses.replace(self.hold, beta_r=self.hold.beta_r * gains.radial)
        dock = None if self.dock is None else dataclasses.replace(self.dock, beta=self.dock.beta * gains.radial)
        angle = self.angle if np.all(np.asarray(gains.push_angle) == 0) else self.angle + gains.push_angle
        return dataclasses.replace(self, gamma=self.gamma * gains.push, angle=angle, hold=hold, dock=dock)

    def moves(self):
        return np.asarray(self.gamma) != 0

    def remaining(self, duration, a: float, rho: float):
        if self.hold is not None or self.dock is not None:
            return None
        done, _ = cf.fadeout_response(1.0, a, self.tau, duration)
        total = self.tau * (math.pi / 2 - 1.0) / a
        left = np.asarray(self.distance, dtype=float) * (1.0 - done / total)
        angle = np.asarray(self.angle, dtype=float)
        return np.stack([left * np.cos(angle), left * np.sin(angle), np.zeros_like(left * angle)], axis=-1)

    def turned(self, turn: float) -> "PushKind":
        """The same push in a direction turned by ``turn`` (rad): a push-direction error."""
        return dataclasses.replace(self, angle=self.angle + turn)

    def _push_translation(self, c0, v0, a, rho, t):
        c, v = _decay_translation(c0, v0, a, t)
        n = np.stack([np.cos(self.angle), np.sin(self.angle)], axis=-1) if np.ndim(self.angle) else \
            np.array([math.cos(self.angle), math.sin(self.angle)])
        d, r = cf.fadeout_response(_col(self.gamma) / rho, a[:, None], self.tau, t)
        n = n[:, None, :] if n.ndim == 2 else n
        return c + d[..., None] * n, v + r[..., None] * n

    def translation(self, c0, v0, a, rho, t):
        if self.hold is not None:
            return _switch_to_radial(self._push_translation, c0, v0, a, rho, t, self.hold.start, self.hold.beta_r,
                                     self.hold.center)
        if self.dock is not None:
            # P1 wholly inside the corridor feels the dock as a plain radial field (planning.seating)
            return _switch_to_radial(self._push_translation, c0, v0, a, rho, t, self.dock.start, self.dock.beta,
                                     self.dock.center)
        return self._push_translation(c0, v0, a, rho, t)

    def closed_form_exits(self, motion: Motion, other: Motion, context: dict):
        """With a dock: the samples from the dock's start on where P1 leaves its planned line, or P2 its pose,
        by more than half the corridor's pad or clearance (P1 must stay wholly inside the corridor, P2 outside)."""
        if self.dock is None:
            return None
        dock = self.dock
        center = np.asarray(dock.center, dtype=float)
        rel = motion.c - (center if center.ndim == 1 else center[:, None, :])
        if np.ndim(self.angle):
            # a push direction per trial (a push-direction error)
            angle = np.asarray(self.angle, dtype=float)[:, None]
            lateral = np.abs(-rel[..., 0] * np.sin(angle) + rel[..., 1] * np.cos(angle))
        else:
            n_vec = np.array([math.cos(float(self.angle)), math.sin(float(self.angle))])
            lateral = np.abs(rel @ np.array([-n_vec[1], n_vec[0]]))
        targets = context["targets"]
        theta1 = targets["inserting"].theta
        pose2 = targets["inserted"]
        off1 = lateral + context["radius"] * np.abs(motion.th - theta1)
        off2 = np.hypot(*np.moveaxis(other.c - context["other_target_centroid"], -1, 0)) + \
            context["other_radius"] * np.abs(other.th - pose2.theta)
        start = dock.start if not np.ndim(dock.start) else np.asarray(dock.start)[:, None]
        return (motion.t >= start) & ((off1 > 0.5 * dock.pad) | (off2 > 0.5 * dock.clearance)), start


@dataclass(frozen=True, eq=False)
class DockKind(FieldKind):
    """The seating dock alone, on the inserted part's side (the corridor's part in that half plane)."""

    dock: Dock
    label: ClassVar[str] = "dock"
    trial_fields: ClassVar[tuple[str, ...]] = ("dock",)

    def field(self) -> Field:
        return self.dock.field()

    @property
    def parameters(self) -> dict:
        return self.dock.parameters

    @classmethod
    def _from_parameters(cls, label: str, p: dict) -> "DockKind":
        return cls(Dock.from_parameters(p))

    def side_dependent(self, t):
        return np.zeros(np.shape(t), dtype=bool)

    def moves(self):
        # the dock acts inside P1's corridor, not on the inserted part on this side
        return False

    def perturbed(self, gains: FieldGains) -> "DockKind":
        return dataclasses.replace(self, dock=dataclasses.replace(self.dock, beta=self.dock.beta * gains.radial))

    def translation(self, c0, v0, a, rho, t):
        """A part on this side outside the corridor (P2) feels no dock: free decay."""
        return _decay_translation(c0, v0, a, t)


class _WrappedKind(FieldKind):
    """A kind made of another one (``inner``): everything is the inner kind's unless overridden."""

    inner: FieldKind
    trial_fields: ClassVar[tuple[str, ...]] = ("inner",)

    def _check_inner(self, what: str) -> None:
        if not isinstance(self.inner, FieldKind):
            raise PlanningError(f"{what}: expected a FieldKind inside, got {type(self.inner).__name__}")

    @property
    def name(self) -> str:
        return self.inner.name

    def field(self) -> Field | None:
        return self.inner.field()

    @property
    def parameters(self) -> dict:
        return self.inner.parameters

    @property
    def active_end(self) -> float:
        return self.inner.active_end

    def end(self) -> float:
        return self.inner.end()

    def side_dependent(self, t):
        return self.inner.side_dependent(t)

    def moves(self):
        return self.inner.moves()

    def remaining(self, duration, a: float, rho: float):
        return self.inner.remaining(duration, a, rho)

    def rates(self, density: float) -> dict[str, float]:
        return self.inner.rates(density)

    def perturbed(self, gains: FieldGains):
        return dataclasses.replace(self, inner=self.inner.perturbed(gains))

    def translation(self, c0, v0, a, rho, t):
        return self.inner.translation(c0, v0, a, rho, t)

    def angle_response(self, th0, om0, a, rho, t):
        return self.inner.angle_response(th0, om0, a, rho, t)

    def samples(self, c0, v0, th0, om0, a, rho, duration, count):
        return self.inner.samples(c0, v0, th0, om0, a, rho, duration, count)


@dataclass(frozen=True, eq=False)
class ActuatedKind(_WrappedKind):
    """Another kind realized by a discrete actuator array of pitch ``pitch`` over ``extent`` (xmin, xmax, ymin,
    ymax) of its half plane (:class:`~fieldassembly.physics.actuators.ActuatorArray`, resultants by its
    ``method``): each cell applies the continuous field at its centre. Per-cell forces have no closed-form motion,
    so the batch engine runs such trials on the exact engine."""

    inner: FieldKind
    pitch: float
    extent: tuple
    method: str = "edges"

    def __post_init__(self) -> None:
        self._check_inner("actuated kind")
        object.__setattr__(self, "pitch", _value(self.pitch, "actuated.pitch", positive=True))

    def build(self, region: Region) -> Field | None:
        from fieldassembly.physics.actuators import ActuatorArray

        inner = self.inner.build(region)
        return None if inner is None else ActuatorArray(inner, self.pitch, self.extent, method=self.method)

    @property
    def parameters(self) -> dict:
        return {**self.inner.parameters, "actuator_pitch": self.pitch}

    def translation(self, c0, v0, a, rho, t):
        return None

    def samples(self, c0, v0, th0, om0, a, rho, duration, count):
        return None


@dataclass(frozen=True, eq=False)
class Corridor:
    """Convex pieces (world frame) around P1's approach line, with P2 (grown by ``clearance``) cut out.

    ``origin`` and ``direction`` (unit) place the line, ``length`` its reach along it, ``pad`` how far the pieces
    reach beyond P1's swept area: a P1 closer than ``pad / 2`` to the line (its angle error times its radius
    included) and within the reach lies wholly inside (:mod:`fieldassembly.assembly.planning.seating`).
    """

    rings: tuple
    origin: tuple[float, float]
    direction: tuple[float, float]
    length: float
    pad: float
    clearance: float

    def __post_init__(self) -> None:
        rings = tuple(np.asarray(r, dtype=float) for r in self.rings)
        if not rings or any(r.ndim != 2 or r.shape[1] != 2 or len(r) < 3 for r in rings):
            raise PlanningError("corridor: expected one or more convex polygons [[x, y], ...]")
        object.__setattr__(self, "rings", rings)
        object.__setattr__(self, "origin", _point(self.origin, "corridor.origin"))
        object.__setattr__(self, "direction", _point(self.direction, "corridor.direction"))
        for name in ("length", "pad", "clearance"):
            object.__setattr__(self, name, _value(getattr(self, name), f"corridor.{name}", nonnegative=True))

    def confine(self, fld: Field) -> Field:
        pieces = [fld.within(ConvexRegion(ring)) for ring in self.rings]
        return pieces[0] if len(pieces) == 1 else FieldSum(tuple(pieces))

    @property
    def parameters(self) -> dict:
        return {"corridor": [r.tolist() for r in self.rings], "corridor_origin": list(self.origin),
                "corridor_direction": list(self.direction), "corridor_length": self.length, "pad": self.pad,
                "clearance": self.clearance}


@dataclass(frozen=True, eq=False)
class CorridorKind(_WrappedKind):
    """Another kind (a push, a curl) confined to P1's corridor, on both sides of the dividing line: a correction
    of P1 once it has entered P2's half plane, which P2, outside the corridor, does not feel."""

    inner: FieldKind
    corridor: Corridor

    def __post_init__(self) -> None:
        self._check_inner("corridor kind")

    @property
    def name(self) -> str:
        return f"{self.inner.name} in corridor"

    def field(self) -> Field | None:
        inner = self.inner.field()
        return None if inner is None else self.corridor.confine(inner)

    @property
    def parameters(self) -> dict:
        return {**self.inner.parameters, **self.corridor.parameters}

    def side_dependent(self, t):
        # the corridor's field is the same on both sides of the dividing line
        return np.zeros(np.shape(t), dtype=bool)

    def closed_form_exits(self, motion: Motion, other: Motion, context: dict):
        """P1 off the corridor's line by more than half its pad (angle error times radius included) or beyond
        its reach, or P2 off its pose by more than half the clearance: the closed form may not hold."""
        cor = self.corridor
        n = np.asarray(cor.direction)
        m = np.array([-n[1], n[0]])
        rel = motion.c - np.asarray(cor.origin)
        along, lateral = rel @ n, np.abs(rel @ m)
        targets = context["targets"]
        off1 = lateral + context["radius"] * np.abs(wrap_angles(motion.th - targets["inserting"].theta))
        off2 = np.hypot(*np.moveaxis(other.c - context["other_target_centroid"], -1, 0)) + \
            context["other_radius"] * np.abs(wrap_angles(other.th - targets["inserted"].theta))
        outside = (off1 > 0.5 * cor.pad) | (along < -0.5 * cor.pad) | (along > cor.length + 0.5 * cor.pad) | \
            (off2 > 0.5 * cor.clearance)
        return outside, 0.0
