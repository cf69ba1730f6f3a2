"""Kinds made of another kind: the actuated kind (an array's real gains), the corridor-confined kind and the kind
with a hold of the inserted part."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fieldassembly.assembly.planning.kinds.base import (
    FieldGains,
    FieldKind,
    Motion,
    Value,
    _checked_pieces,
    _plain,
    _point,
    _points,
    _scalar,
    _value,
    convex_regions,
)
from fieldassembly.errors import PlanningError
from fieldassembly.geometry.pose import wrap_angles
from fieldassembly.physics.fields.affine import Radial
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.regions import Region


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
        object.__setattr__(self, "rings", _checked_pieces(self.rings, "corridor"))
        object.__setattr__(self, "origin", _point(self.origin, "corridor.origin"))
        object.__setattr__(self, "direction", _point(self.direction, "corridor.direction"))
        for name in ("length", "pad", "clearance"):
            object.__setattr__(self, name, _value(getattr(self, name), f"corridor.{name}", nonnegative=True))

    def confine(self, fld: Field) -> Field:
        pieces = [fld.within(region) for region in convex_regions(self.rings)]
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


@dataclass(frozen=True, eq=False)
class HeldKind(_WrappedKind):
    """Another kind plus a hold: a static radial field ``-beta (p - center)`` (eq. 6) confined to ``region`` (convex
    pieces, world frame), the inserted part grown by a clearance. A correction that moves the inserting part beside
    the inserted one (backing a jammed P1 off its seat) holds P2 where it belongs; the same kind acts on both sides
    of the dividing line. Reported as ``<inner> + hold``. No closed form (the region follows P2's sensed pose, and
    the inserting part touches it): its trials run on the exact engine."""

    inner: FieldKind
    beta: Value
    center: tuple
    region: tuple
    trial_fields: ClassVar[tuple[str, ...]] = ("inner", "beta", "center")

    def __post_init__(self) -> None:
        self._check_inner("held kind")
        object.__setattr__(self, "beta", _value(self.beta, "held.hold_beta", positive=True))
        object.__setattr__(self, "center", _points(self.center, "held.hold_center"))
        object.__setattr__(self, "region", _checked_pieces(self.region, "held.hold_region"))

    @property
    def name(self) -> str:
        return f"{self.inner.name} + hold"

    def field(self) -> Field | None:
        hold = Radial(_scalar(self.beta, "held.hold_beta"), _point(self.center, "held.hold_center"))
        pieces = [hold.within(region) for region in convex_regions(self.region)]
        inner = self.inner.field()
        return FieldSum(tuple(pieces) + (() if inner is None else (inner,)))

    @property
    def parameters(self) -> dict:
        return {**self.inner.parameters, "hold_beta": _plain(self.beta), "hold_center": _plain(self.center),
                "hold_region": _plain(self.region)}

    def side_dependent(self, t):
        # the same field on both sides of the dividing line
        return np.zeros(np.shape(t), dtype=bool)

    def perturbed(self, gains: FieldGains) -> "HeldKind":
        return dataclasses.replace(self, inner=self.inner.perturbed(gains), beta=self.beta * gains.radial)

    def translation(self, c0, v0, a, rho, t):
        return None

    def samples(self, c0, v0, th0, om0, a, rho, duration, count):
        return None
