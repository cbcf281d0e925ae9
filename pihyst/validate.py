"""Checks of user-supplied numbers, vectors and signals, shared by every module.

Each check accepts Python and numpy scalars alike, quotes the bad value in its message and
raises the error class the caller names (a :class:`pihyst.errors.PihystError` subclass).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ModelValidationError, PihystError

_REAL = (int, float, np.integer, np.floating)


def is_number(v: Any) -> bool:
    """True for a finite real scalar (Python or numpy), never for a bool."""
    return isinstance(v, _REAL) and not isinstance(v, (bool, np.bool_)) and math.isfinite(float(v))


def number(
    name: str,
    v: Any,
    *,
    positive: bool = False,
    nonneg: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    error: type[PihystError] = ModelValidationError,
) -> float:
    """``v`` as a float, checked to be finite (and positive, >= 0, or within bounds if asked)."""
    if not is_number(v):
        raise error(f"`{name}` must be a finite number; got {v!r}")
    f = float(v)
    if positive and not f > 0:
        raise error(f"`{name}` must be a positive number; got {v!r}")
    if nonneg and not f >= 0:
        raise error(f"`{name}` must be a number >= 0; got {v!r}")
    if minimum is not None and f < minimum:
        raise error(f"`{name}` must be at least {minimum:g}; got {v!r}")
    if maximum is not None and f > maximum:
        raise error(f"`{name}` must be at most {maximum:g}; got {v!r}")
    return f


def integer(
    name: str,
    v: Any,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
    error: type[PihystError] = ModelValidationError,
) -> int:
    """``v`` as an int (Python or numpy integer, or an integral float), checked against bounds."""
    ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
    if not ok and isinstance(v, (float, np.floating)) and math.isfinite(v) and float(v).is_integer():
        ok = True
    if not ok:
        raise error(f"`{name}` must be an integer; got {v!r}")
    i = int(v)
    if minimum is not None and i < minimum:
        raise error(f"`{name}` must be an integer >= {minimum}; got {v!r}")
    if maximum is not None and i > maximum:
        raise error(f"`{name}` must be an integer <= {maximum}; got {v!r}")
    return i


def vector(
    name: str, v: Any, *, min_len: int = 1, error: type[PihystError] = ModelValidationError
) -> np.ndarray:
    """``v`` as a 1-D float array of at least ``min_len`` finite values."""
    try:
        a = np.array(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise error(f"`{name}` must be a list of numbers; got {v!r:.80}") from None
    if a.size < min_len:
        raise error(f"`{name}` needs at least {min_len} value(s); got {a.size}")
    if not np.all(np.isfinite(a)):
        raise error(f"`{name}` must be finite; got {a.tolist()}")
    return a


def signal(
    x: Any, *, name: str = "the input signal", error: type[PihystError] = ModelValidationError
) -> np.ndarray:
    """``x`` as a contiguous 1-D float array of finite samples; the message names the first bad one."""
    try:
        a = np.ascontiguousarray(x, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be a 1-D array of numbers; got {type(x).__name__}") from None
    if a.ndim != 1:
        raise error(f"{name} must be 1-D; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise error(f"{name} must be finite; sample {bad} is {a[bad]}")
    return a
