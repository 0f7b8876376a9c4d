"""Argument checks of the public functions: each refuses a value before any work, with the
project's error (or a TypeError for an object of the wrong type) naming the argument, the
value and what was expected. A bool is not a number here (``True`` is no torque limit)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InvalidArgumentError


def is_real(value) -> bool:
    """A real number that is not a bool (numpy's numbers included)."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real)


def finite(name: str, value) -> float:
    """``value`` as a float, if it is a finite real number."""
    if not is_real(value):
        raise InvalidArgumentError(f"{name}={value!r} is not a number; expected a finite number")
    if not math.isfinite(value):
        raise InvalidArgumentError(f"{name}={value!r} is not a finite number")
    return float(value)


def integer(name: str, value, low: int, high: float = math.inf, why: str = "") -> int:
    """``value`` as an int, if it is an integer (not a bool) in [low, high]; ``why`` says what
    bounds it above."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(f"{name}={value!r}; expected an integer >= {low}")
    if value < low or value > high:
        bounds = f">= {low}" if high == math.inf else f"in {low} .. {high}"
        raise InvalidArgumentError(
            f"{name}={value!r}; expected an integer {bounds}" + (f" ({why})" if why else "")
        )
    return int(value)


def flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name}={value!r}; expected True or False")
    return bool(value)


def instance(name: str, value, cls: type, expected: str):
    """``value`` if it is a ``cls``; a TypeError saying ``expected`` otherwise."""
    if not isinstance(value, cls):
        raise TypeError(f"{name}={value!r}; expected {expected}")
    return value


def numbers_of(name: str, value, finite: bool = True) -> np.ndarray:
    """``value`` as an array of floats (finite ones, with ``finite``)."""
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or (finite and not np.all(np.isfinite(out))):
        kind = "finite numbers" if finite else "numbers"
        raise InvalidArgumentError(f"{name}={value!r:.80}; expected an array of {kind}")
    return out


def reals(name: str, value, n: int, what: str) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats (a list, tuple or array of numbers, not a
    string); ``what`` names them in the message."""
    ok = not isinstance(value, (str, bytes)) and hasattr(value, "__len__") and len(value) == n
    ok = ok and all(is_real(v) and math.isfinite(v) for v in value)
    if not ok:
        raise InvalidArgumentError(f"{name}={value!r}; expected {what}")
    return tuple(float(v) for v in value)
