"""Time profiles g(t) of the fields: constant, the paper's fade-out (eq. 11), user profiles.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import integrate

from fieldassembly.errors import InvalidFieldError
from fieldassembly.validators import describe, number

__all__ = ["Profile", "Constant", "FadeOut", "UserProfile"]


def _times(t) -> np.ndarray:
    """Times as a float array (any shape), or InvalidFieldError naming what came."""
    try:
        return np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise InvalidFieldError(f"time: expected a number or an array of numbers, got {describe(t)}") from None


def _time(t) -> float:
    """One time as a float, or InvalidFieldError naming what came (the resultants' entry check)."""
    if type(t) is float:
        return t
    if not isinstance(t, (str, bytes)):
        try:
            return float(t)
        except (TypeError, ValueError):
            pass
    raise InvalidFieldError(f"time: expected a number or an array of numbers, got {describe(t)}")


# ----------------------------------------------------------------------------------------------
# Time profiles
# ----------------------------------------------------------------------------------------------


class Profile(ABC):
    """A scalar time profile g(t) multiplying a spatial field.

    Attributes
    ----------
    breakpoints : tuple of float
        Times where g or its derivative jumps; the integrator restarts there.
    support : (float, float)
        Interval outside which g is zero (the end may be ``inf``).
    """

    breakpoints: tuple[float, ...] = ()
    support: tuple[float, float] = (-math.inf, math.inf)

    @abstractmethod
    def __call__(self, t):
        """g at time ``t`` (scalar or array)."""

    def value_at(self, time: float) -> float:
        """g at one time, as a float: the scalar path of the field resultant (the same value as ``self(time)``)."""
        return float(self(time))

    @property
    def integral(self) -> float:
        """G = ∫ g dt over the support (``inf`` when it does not converge)."""
        lo, hi = self.support
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return math.inf
        points = [p for p in self.breakpoints if lo < p < hi]
        value, _ = integrate.quad(lambda t: float(self(t)), lo, hi, points=points or None,
                                  epsabs=1e-13, epsrel=1e-12, limit=200)
        return value

    def end(self) -> float:
        """The time after which g is zero."""
        return self.support[1]

    def constant_on(self, t0: float, t1: float) -> bool:
        """Whether g is constant on ``[t0, t1]``: here, where the support leaves it zero throughout."""
        lo, hi = self.support
        return t0 >= hi or t1 < lo


@dataclass(frozen=True)
class Constant(Profile):
    """g(t) = ``value`` from ``start`` on, 0 before it (a static field, switched on at ``start``).

    Parameters
    ----------
    value : float
        The constant factor.
    start : float
        Switch-on time (default ``-inf``: always on). A finite start is a breakpoint.
    """

    value: float = 1.0
    start: float = -math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", number(self.value, "Constant.value"))
        start = float(self.start) if isinstance(self.start, (int, float)) and not isinstance(self.start, bool) \
            else math.nan
        if math.isnan(start) or start == math.inf:
            raise InvalidFieldError(f"Constant.start: expected a finite time or -inf, got {self.start!r}")
        object.__setattr__(self, "start", start)

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return (self.start,) if math.isfinite(self.start) else ()

    @property
    def support(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.start, math.inf)

    def __call__(self, t):
        t = _times(t)
        return np.where(t >= self.start, self.value, 0.0)[()]

    def value_at(self, time: float) -> float:
        return self.value if time >= self.start else 0.0

    def constant_on(self, t0: float, t1: float) -> bool:
        return t0 >= self.start or t1 < self.start

    @property
    def integral(self) -> float:
        return math.inf if self.value != 0.0 else 0.0


@dataclass(frozen=True)
class FadeOut(Profile):
    """The paper's dynamic profile, time-scaled: g(t) = 1 - sin((t - t0)/tau) on [t0, t0 + tau pi/2].

    It is zero before ``t0`` and after ``t0 + tau pi/2``. With ``t0 = 0, tau = 1`` this is the profile
    of eqs. 11 and (16); its integral is G = tau (pi/2 - 1) (docs/notes.md, rotation and push laws).

    Parameters
    ----------
    t0 : float
        Start time, in time units.
    tau : float
        Time scale, > 0.
    """

    t0: float = 0.0
    tau: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0", number(self.t0, "FadeOut.t0"))
        tau = number(self.tau, "FadeOut.tau")
        if tau <= 0:
            raise InvalidFieldError(f"FadeOut.tau: expected > 0, got {self.tau!r}")
        object.__setattr__(self, "tau", tau)

    @property
    def duration(self) -> float:
        """Length of the active phase, tau pi/2."""
        return self.tau * math.pi / 2.0

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return (self.t0, self.t0 + self.duration)

    @property
    def support(self) -> tuple[float, float]:  # type: ignore[override]
        return (self.t0, self.t0 + self.duration)

    def __call__(self, t):
        t = _times(t)
        s = (t - self.t0) / self.tau
        active = (s >= 0.0) & (s <= math.pi / 2.0)
        return np.where(active, 1.0 - np.sin(np.clip(s, 0.0, math.pi / 2.0)), 0.0)[()]

    def value_at(self, time: float) -> float:
        s = (time - self.t0) / self.tau
        return 1.0 - math.sin(s) if 0.0 <= s <= math.pi / 2.0 else 0.0

    @property
    def integral(self) -> float:
        return self.tau * (math.pi / 2.0 - 1.0)


@dataclass(frozen=True)
class UserProfile(Profile):
    """A profile given by a user function ``func(t) -> float``.

    Parameters
    ----------
    func : callable
        g(t); must accept a float. Values outside ``support`` are taken as zero.
    support : (float, float)
        Where g may be non-zero. A finite support gives a finite integral G.
    breakpoints : sequence of float
        Times where g or its derivative jumps, so the integrator restarts there.
    """

    func: Callable[[float], float]
    support: tuple[float, float] = (0.0, math.inf)
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not callable(self.func):
            raise InvalidFieldError(f"UserProfile.func: expected a callable, got {self.func!r}")
        try:
            lo, hi = (float(v) for v in self.support)
        except (TypeError, ValueError):
            raise InvalidFieldError(f"UserProfile.support: expected two times (lo, hi), got "
                                    f"{describe(self.support)}") from None
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise InvalidFieldError(f"UserProfile.support: expected lo < hi, got {self.support!r}")
        object.__setattr__(self, "support", (lo, hi))
        try:
            breaks = [float(p) for p in self.breakpoints]
        except (TypeError, ValueError):
            raise InvalidFieldError(f"UserProfile.breakpoints: expected times, "
                                    f"got {describe(self.breakpoints)}") from None
        pts = tuple(sorted({p for p in (*breaks, lo, hi) if math.isfinite(p)}))
        object.__setattr__(self, "breakpoints", pts)

    def __call__(self, t):
        t_arr = _times(t)
        lo, hi = self.support
        values = np.vectorize(lambda s: self._value(s) if lo <= s <= hi else 0.0, otypes=[float])(t_arr)
        return values[()]

    def _value(self, t: float) -> float:
        value = self.func(t)
        try:
            return float(value)
        except (TypeError, ValueError):
            raise InvalidFieldError(f"UserProfile.func: expected a number from func({t!r}), got "
                                    f"{describe(value)}") from None
