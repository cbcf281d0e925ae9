"""Checks of user-supplied numbers, vectors and signals, shared by every module.

Each check accepts Python and numpy scalars alike, quotes the bad value in its message and
raises the error class the caller names (a :class:`pihyst.errors.PihystError` subclass).
"""

from __future__ import annotations

import math
import unicodedata
from typing import Any

import numpy as np

from ._bounds import bounded
from .errors import ModelValidationError, PihystError

_REAL = (int, float, np.integer, np.floating)

#: Sample periods a model accepts, seconds: from 1 ns (1 GHz) to 1000 s. Every constant derived
#: from ``dt`` (rates ``1/dt``, the predictor's ``q = delay/dt`` and ``q (q+1)/2``, creep poles
#: ``exp(-dt/tau)``) is then a finite double, so an exported C header always compiles.
MIN_DT = 1e-9
MAX_DT = 1e3

#: Longest unit label, characters.
MAX_UNIT_CHARS = 32

#: Characters a unit label may hold besides letters (any script, e.g. ``µ``) and digits.
UNIT_SYMBOLS = " %/._^-()°·²³+*"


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
    return bounded(name, float(v), positive=positive, nonneg=nonneg, minimum=minimum, maximum=maximum,
                   error=error, quoted=v)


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


def sample_period(v: Any, *, name: str = "dt", error: type[PihystError] = ModelValidationError) -> float:
    """``v`` as a sample period in seconds, within [:data:`MIN_DT`, :data:`MAX_DT`]."""
    f = number(name, v, positive=True, error=error)
    if not MIN_DT <= f <= MAX_DT:
        raise error(
            f"`{name}` must be a sample period between {MIN_DT:g} s and {MAX_DT:g} s; got {v!r}"
        )
    return f


def unit_label(name: str, v: Any, *, error: type[PihystError] = ModelValidationError) -> str:
    """``v`` as a unit label: at most :data:`MAX_UNIT_CHARS` letters, digits and :data:`UNIT_SYMBOLS`.

    A unit is written into page text, C comments and CSV files; holding it to this set keeps it
    text everywhere (no markup, comment ends, line breaks, formulas or lone surrogates), while
    ``µm``, ``°C``, ``m/s²``, ``V (amp)`` and ``%`` stay possible.
    """
    if not isinstance(v, str):
        raise error(f"`{name}` must be a string; got {type(v).__name__}")
    if len(v) > MAX_UNIT_CHARS:
        raise error(f"`{name}` must be at most {MAX_UNIT_CHARS} characters; got {len(v)} ({v[:40]!r}...)")
    for i, c in enumerate(v):
        cat = unicodedata.category(c)
        if not (cat[0] in "LN" or c in UNIT_SYMBOLS):
            raise error(
                f"`{name}` must hold only letters, digits, spaces and {UNIT_SYMBOLS.strip()!s}; "
                f"got {c!a} at position {i} of {v!a}"
            )
    return v
