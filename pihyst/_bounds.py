"""The bounds check of one finite float, in plain Python.

:func:`pihyst.validate.number` checks any real scalar (Python or NumPy) with it; the command
line's argument types check their floats with it directly, so that parsing a command imports no
NumPy before ``fit --batch`` and ``experiment --sweep`` have started their warm fork server
(docs/fleets.md).
"""

from __future__ import annotations

from .errors import PihystError


def bounded(
    name: str,
    f: float,
    *,
    positive: bool = False,
    nonneg: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    error: type[PihystError],
    quoted: object = None,
) -> float:
    """``f`` (a finite float) checked to be positive, >= 0, or within bounds if asked; the
    message names ``name`` and quotes ``quoted`` (the value as it was given; default ``f``)."""
    q = f if quoted is None else quoted
    if positive and not f > 0:
        raise error(f"`{name}` must be a positive number; got {q!r}")
    if nonneg and not f >= 0:
        raise error(f"`{name}` must be a number >= 0; got {q!r}")
    if minimum is not None and f < minimum:
        raise error(f"`{name}` must be at least {minimum:g}; got {q!r}")
    if maximum is not None and f > maximum:
        raise error(f"`{name}` must be at most {maximum:g}; got {q!r}")
    return f
