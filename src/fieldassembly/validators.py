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
    "cone_half_angle",
    "relative_error",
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
