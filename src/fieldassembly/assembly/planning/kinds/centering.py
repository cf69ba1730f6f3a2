"""The kinds that center and turn a part: the radial field (eq. 6), the curl (eqs. 11-15), the radial hold."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fieldassembly.assembly.planning.kinds.base import (
    RK_STEPS,
    FieldGains,
    FieldKind,
    Motion,
    Value,
    _col,
    _plain,
    _point,
    _radial_translation,
    _scalar,
    _value,
)
from fieldassembly.physics import closed_form as cf
from fieldassembly.physics import kernels
from fieldassembly.physics.fields.affine import Curl, Radial
from fieldassembly.physics.fields.base import Field
from fieldassembly.physics.fields.profiles import Constant, FadeOut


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
        disp, rate = kernels.fadeout_response(_col(self.beta) / rho, a[:, None], self.tau, t)
        return th + disp, om + rate

    def translation(self, c0, v0, a, rho, t):
        """No closed form at arbitrary times: the off-centre drift is integrated (:meth:`samples`)."""
        return None

    def samples(self, c0, v0, th0, om0, a, rho, duration, count):
        """The off-centre drift through the active phase (RK4, :data:`RK_STEPS` steps), then the oscillator.

        With the offset as a complex number ``z = (x - ox) + i (y - oy)``:
        ``z'' = -a z' - (beta_r/rho) z + i (beta g(t)/rho) z`` (the drift of docs/notes.md). The last sample is the
        stage end.
        """
        o = np.asarray(self.center, dtype=float)
        beta = np.asarray(self.beta, dtype=float) * np.ones_like(a)
        w_sq = (np.asarray(self.hold_beta_r, dtype=float) * np.ones_like(a) / rho) if self.hold_beta_r is not None \
            else np.zeros_like(a)
        tau = float(self.tau)
        t_active = np.minimum(duration, tau * math.pi / 2)
        z = (c0[:, 0] - o[0]) + 1j * (c0[:, 1] - o[1])
        u = v0[:, 0] + 1j * v0[:, 1]
        # the curl's complex stiffness i beta g(s) / rho at each step's start, middle and end (compiled: 30 numpy
        # calls per step on one chunk's trials were 44 % of a closed-loop trial, benchmarks/speed.py)
        t_rk, z_rk, u_rk = kernels.curl_drift(z, u, a, w_sq, beta, rho, tau, t_active, RK_STEPS,
                                              max(1, RK_STEPS // 64))
        z, u = z_rk[:, -1], u_rk[:, -1]
        rest = np.maximum(duration - t_active, 0.0)
        t_after = rest[:, None] * np.linspace(0.0, 1.0, count)[None, 1:]
        x, v = kernels.oscillator_response(np.stack([z.real, z.imag], -1)[:, None, :],
                                           np.stack([u.real, u.imag], -1)[:, None, :], a[:, None], w_sq[:, None], t_after)
        xr, xi, vr, vi = x[..., 0], x[..., 1], v[..., 0], v[..., 1]
        t_all = np.concatenate([t_rk, t_active[:, None] + t_after], axis=1)
        z_all = np.concatenate([z_rk, xr + 1j * xi], axis=1)
        u_all = np.concatenate([u_rk, vr + 1j * vi], axis=1)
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
