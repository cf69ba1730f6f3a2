"""The kinds that slide a part: the push (eqs. 16-17), the seating dock and the push that docks."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fieldassembly.assembly.planning.kinds.base import (
    FieldGains,
    FieldKind,
    Motion,
    Value,
    _checked_pieces,
    _col,
    convex_regions,
    _decay_translation,
    _plain,
    _points,
    _scalar,
    _switch_to_radial,
    _value,
)
from fieldassembly.assembly.planning.kinds.centering import RadialHold
from fieldassembly.errors import PlanningError
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics import kernels
from fieldassembly.physics.fields.affine import Push, Radial
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.profiles import Constant, FadeOut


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
        object.__setattr__(self, "corridor", _checked_pieces(self.corridor, "dock.corridor"))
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
    radial = Radial(beta, tuple(center), profile=Constant(start=float(start)))
    pieces = [radial.within(region) for region in convex_regions(corridor)]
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
        d, r = kernels.fadeout_response(_col(self.gamma) / rho, a[:, None], self.tau, t)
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
