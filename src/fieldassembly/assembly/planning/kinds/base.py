"""What every field kind is (:class:`FieldKind`, :class:`NoField`), the per-trial value helpers and the
closed-form pieces the kinds share: the radial oscillator (eq. 8, docs/notes.md) and free decay."""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from fieldassembly.errors import PlanningError
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics import kernels
from fieldassembly.physics.fields.base import Field
from fieldassembly.physics.fields.regions import ConvexRegion, Region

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


def _checked_pieces(value, where: str) -> tuple[np.ndarray, ...]:
    """One or more polygons ``[[x, y], ...]`` (convex pieces of a region, world frame) as float arrays."""
    rings = tuple(np.asarray(r, dtype=float) for r in value)
    if not rings or any(r.ndim != 2 or r.shape[1] != 2 or len(r) < 3 for r in rings):
        raise PlanningError(f"{where}: expected one or more convex polygons [[x, y], ...]")
    return rings


_REGIONS: dict = {}
_REGIONS_KEPT = 64


def convex_regions(rings) -> tuple[ConvexRegion, ...]:
    """The :class:`~fieldassembly.physics.fields.regions.ConvexRegion` of each ring, made once per ring array.

    A batch's trials share their kind's ring arrays (only the per-trial values are taken per trial), and each
    region checks its polygon (convexity, area) at 0.2 ms: once for a Monte Carlo run, not once per trial's field.
    A ring is found again by identity and checked equal in value; at most :data:`_REGIONS_KEPT` sets are kept."""
    key = tuple(id(r) for r in rings)
    hit = _REGIONS.get(key)
    if hit is not None and all(a is b and np.array_equal(a, c) for a, b, c in zip(hit[0], rings, hit[1])):
        return hit[2]
    if len(_REGIONS) >= _REGIONS_KEPT:
        _REGIONS.clear()
    regions = tuple(ConvexRegion(r) for r in rings)
    _REGIONS[key] = (tuple(rings), tuple(np.array(r, dtype=float) for r in rings), regions)
    return regions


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
    """The damped oscillator of each axis about ``center`` (eq. 8, corrected in docs/notes.md)."""
    # one centre for every trial, or one per trial ((N, 2): a re-aimed dock); both axes in one call, on a last
    # axis, so that each trial's exponentials are computed once
    o = np.asarray(center, dtype=float)
    o_b = o if o.ndim == 1 else o[:, None, :]
    w_sq = np.asarray(_col(beta) / rho)
    x, v = kernels.oscillator_response((c0 - o)[:, None, :], v0[:, None, :], a[:, None], w_sq, np.asarray(t))
    return x + o_b, v


def _decay_translation(c0, v0, a, t):
    disp0, vel0 = kernels.decay_response(v0[:, None, :], a[:, None], t)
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
        t = np.asarray(t, dtype=float)
        if kernels.shared_rows(a, t):
            # one rate and one time grid for every trial: the factors once, scaled by each trial's rate
            d1, r1 = cf.decay_response(1.0, a[:1, None], t[:1] if t.ndim == 2 else t)
            return th0[:, None] + om0[:, None] * d1, om0[:, None] * r1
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
