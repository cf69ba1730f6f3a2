"""The checks every public constructor and function runs on its inputs, written once.

Each check takes the value, ``where`` (the name the message starts with: a parameter, an attribute
``Class.field``, a key path) and the error class of the caller's layer (``errors.py`` lists one per
layer). Every message says what was expected and what came, for example
``damping: expected a finite number > 0, got -1.0``. Large inputs are never echoed whole.

>>> positive(2, "damping")
2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from fieldassembly.errors import FieldAssemblyError, InvalidFieldError

__all__ = [
    "describe",
    "number",
    "positive",
    "nonnegative",
    "in_range",
    "integer",
    "pair",
    "points",
    "cone_half_angle",
    "relative_error",
    "Bound",
    "check_bounds",
]

ErrorType = type[FieldAssemblyError]


def describe(value: Any, limit: int = 60) -> str:
    """A short description of a value for a message: its repr when short, else its kind and size."""
    if isinstance(value, dict):
        return f"a mapping of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, np.ndarray) and value.size > 8:
        return f"an array of shape {value.shape}"
    if isinstance(value, str) and len(value) > limit:
        return repr(value[:limit] + "…")
    text = repr(value)
    return text if len(text) <= limit + 3 else text[:limit] + "…"


def number(value: Any, where: str, error: ErrorType = InvalidFieldError) -> float:
    """``value`` as a finite float (booleans are not numbers)."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{where}: expected a number, got {describe(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise error(f"{where}: expected a number, got {describe(value)}") from None
    if not math.isfinite(out):
        raise error(f"{where}: expected a finite number, got {describe(value)}")
    return out


def positive(value: Any, where: str, error: ErrorType = InvalidFieldError) -> float:
    """A finite number > 0."""
    out = _finite_or(value, where, error, "> 0")
    if not out > 0.0:
        raise error(f"{where}: expected a finite number > 0, got {describe(value)}")
    return out


def nonnegative(value: Any, where: str, error: ErrorType = InvalidFieldError) -> float:
    """A finite number >= 0 (a magnitude, a bound, a coefficient)."""
    out = _finite_or(value, where, error, ">= 0")
    if out < 0.0:
        raise error(f"{where}: expected a finite number >= 0, got {describe(value)}")
    return out


def _finite_or(value: Any, where: str, error: ErrorType, bound: str) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{where}: expected a finite number {bound}, got {describe(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise error(f"{where}: expected a finite number {bound}, got {describe(value)}") from None
    if not math.isfinite(out):
        raise error(f"{where}: expected a finite number {bound}, got {describe(value)}")
    return out


def points(value: Any, where: str, error: ErrorType = InvalidFieldError) -> np.ndarray:
    """Points as a float array of shape (..., 2), or the layer's ``error`` naming ``where`` and what came."""
    try:
        pts = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{where}: expected (..., 2) numbers, got {describe(value)}") from None
    if pts.ndim == 0 or pts.shape[-1] != 2:
        raise error(f"{where}: expected an array of shape (..., 2), got shape {pts.shape}")
    return pts


def in_range(value: Any, where: str, low: float, high: float, error: ErrorType = InvalidFieldError, *,
             low_open: bool = False, high_open: bool = False) -> float:
    """A finite number in the interval from ``low`` to ``high`` (closed unless ``*_open``)."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    out = _finite_or(value, where, error, f"in {interval}")
    below = out <= low if low_open else out < low
    above = out >= high if high_open else out > high
    if below or above:
        raise error(f"{where}: expected a number in {interval}, got {describe(value)}")
    return out


def integer(value: Any, where: str, minimum: int | None = None, maximum: int | None = None,
            error: ErrorType = InvalidFieldError) -> int:
    """An integer (not a bool, not a float) within the optional bounds."""
    bounds = ("" if minimum is None and maximum is None else
              f" >= {minimum}" if maximum is None else
              f" <= {maximum}" if minimum is None else f" in [{minimum}, {maximum}]")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise error(f"{where}: expected an integer{bounds}, got {describe(value)}")
    out = int(value)
    if (minimum is not None and out < minimum) or (maximum is not None and out > maximum):
        raise error(f"{where}: expected an integer{bounds}, got {out}")
    return out


def pair(value: Any, where: str, error: ErrorType = InvalidFieldError) -> np.ndarray:
    """A read-only (2,) array of finite numbers, from any pair ``(x, y)``."""
    try:
        out = np.array(value, dtype=float).reshape(2)
    except (TypeError, ValueError):
        raise error(f"{where}: expected a pair (x, y), got {describe(value)}") from None
    if not np.all(np.isfinite(out)):
        raise error(f"{where}: expected finite numbers, got {describe(value)}")
    out.setflags(write=False)
    return out


def cone_half_angle(value: Any, where: str, error: ErrorType = InvalidFieldError) -> float:
    """A velocity-cone half-angle in ``[0, pi/2)``.

    A cone of pi/2 or wider contains directions with no component along the push, so a damper could
    stall in free space.
    """
    out = nonnegative(value, where, error)
    if out >= math.pi / 2:
        raise error(f"{where}: expected a cone half-angle in [0, pi/2), got {describe(value)}; a cone of pi/2 "
                    "or wider admits velocities that do not advance along the push")
    return out


def relative_error(value: Any, where: str, error: ErrorType = InvalidFieldError) -> float:
    """A relative error in ``[0, 1)`` (1 would let a magnitude or the damping vanish)."""
    out = nonnegative(value, where, error)
    if out >= 1.0:
        raise error(f"{where}: expected a relative error in [0, 1), got {describe(value)}")
    return out


@dataclass(frozen=True)
class Bound:
    """The type and range of one setting, written once: the settings dataclass checks its fields with it and the
    scenario schema (:mod:`fieldassembly.io.scenario`) builds its keys from it, so the two never disagree.

    Parameters
    ----------
    kind : {float, int, bool, str}
        The setting's type (a float accepts an int; a bool is never a number).
    low, high : float or None
        The interval's ends (None: unbounded on that side).
    low_open, high_open : bool
        Whether an end is excluded.
    choices : tuple of str
        The allowed values of a ``str`` setting.
    optional : bool
        Whether None is allowed (it then means "derive the value", documented by the setting).

    Examples
    --------
    >>> Bound(float, 0.0, 1.0, low_open=True).check(0.5, "planner.settle_fraction")
    0.5
    >>> Bound(float, 0.0, 1.0, low_open=True).interval()
    '(0, 1]'
    """

    kind: type = float
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    optional: bool = False

    def interval(self) -> str:
        """The range as text: ``> 0``, ``>= 1``, ``<= 2``, ``[0, 1)``, or empty when unbounded."""
        if self.low is None and self.high is None:
            return ""
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"

    def check(self, value: Any, where: str, error: ErrorType = InvalidFieldError) -> Any:
        """``value`` checked and converted (float, int, bool or str), or the layer's ``error`` naming ``where``."""
        if value is None and self.optional:
            return None
        if self.kind is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise error(f"{where}: expected true or false, got {describe(value)}")
            return bool(value)
        if self.kind is str:
            if value not in self.choices:
                raise error(f"{where}: expected one of {', '.join(repr(c) for c in self.choices)}, got "
                            f"{describe(value)}")
            return value
        if self.kind is int:
            low = None if self.low is None else int(self.low) + int(self.low_open)
            high = None if self.high is None else int(self.high) - int(self.high_open)
            return integer(value, where, low, high, error)
        text = self.interval()
        two_sided = self.low is not None and self.high is not None
        out = _finite_or(value, where, error, f"in {text}" if two_sided else text) if text else number(value, where, error)
        below = self.low is not None and (out <= self.low if self.low_open else out < self.low)
        above = self.high is not None and (out >= self.high if self.high_open else out > self.high)
        if below or above:
            kind = "a number in " if two_sided else "a finite number "
            raise error(f"{where}: expected {kind}{text}, got {describe(value)}")
        return out


def check_bounds(settings: Any, prefix: str, error: ErrorType = InvalidFieldError) -> None:
    """Check and convert, in place, every field of a frozen settings dataclass named in its ``BOUNDS``.

    Messages name the field as ``prefix.field`` (the scenario's key path where the settings come from one).
    """
    bounds = type(settings).BOUNDS
    for item in fields(settings):
        if item.name in bounds:
            value = bounds[item.name].check(getattr(settings, item.name), f"{prefix}.{item.name}", error)
            object.__setattr__(settings, item.name, value)
