"""Checks of the values a browser sends, before they touch a tab's state.

viser does not enforce a widget's ``min``, ``max`` or ``options`` on incoming messages (a
websocket client can send NaN, ``1e308`` or an option that does not exist), and its number
boxes accept values beyond a slider's range. Every panel therefore passes what arrives
through these checks: a refused value is answered with a message naming the allowed range
and the widget is reset to the state's value (:func:`guard`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import pihyst
from pihyst.errors import InputError

from .state import TabState

InputRefused = InputError  # a value from the browser the workbench does not accept


def fmt(v: float) -> str:
    """A number for a message or a range: up to 6 significant digits, no float noise."""
    return f"{v:.6g}"


def number(label: str, v: Any, *, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> float:
    """``v`` as a finite float (an int when ``integer``) within ``[lo, hi]`` (open ends if asked)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputRefused(f"{label} must be a finite number; got {v!r}")
    f = float(v)
    if integer and not f.is_integer():
        raise InputRefused(f"{label} must be a whole number; got {fmt(f)}")
    lo_bad = lo is not None and (f <= lo if lo_open else f < lo)
    hi_bad = hi is not None and (f >= hi if hi_open else f > hi)
    if lo_bad or hi_bad:
        left = "-inf" if lo is None else fmt(lo)
        right = "inf" if hi is None else fmt(hi)
        brackets = ("(" if lo_open or lo is None else "[") + left + ", " + right + \
            (")" if hi_open or hi is None else "]")
        raise InputRefused(f"{label} = {fmt(f)} is outside its allowed range {brackets}")
    return int(f) if integer else f


def option(label: str, v: Any, options: Sequence[str]) -> str:
    """``v`` if it is one of ``options``."""
    if not isinstance(v, str) or v not in options:
        raise InputRefused(f"{label} must be one of {', '.join(map(str, options))}; got {v!r}")
    return v


def flag(label: str, v: Any) -> bool:
    """``v`` if it is a checkbox's true or false."""
    if not isinstance(v, bool):
        raise InputRefused(f"{label} must be on or off; got {v!r}")
    return v


def text(label: str, v: Any, *, max_len: int = 200) -> str:
    """``v`` as a line of text of at most ``max_len`` characters."""
    if not isinstance(v, str) or len(v) > max_len or "\n" in v:
        raise InputRefused(f"{label} must be one line of at most {max_len} characters")
    return v


def nice_ceil(v: float) -> float:
    """``v`` rounded up to two significant digits (0.68568 -> 0.69), for slider ranges."""
    if v <= 0 or not math.isfinite(v):
        return v
    e = math.floor(math.log10(v)) - 1
    return math.ceil(v / 10.0**e - 1e-9) * 10.0**e


def digits_for(top: float, significant: int = 6) -> int:
    """Decimals that show ``significant`` digits of numbers up to ``top`` (0 to 7)."""
    if top <= 0 or not math.isfinite(top):
        return 3
    return int(min(7, max(0, significant - 1 - math.floor(math.log10(top)))))


def guard(state: TabState, handle, check: Callable[[Any], Any], apply: Callable[[Any], None],
          current: Callable[[], Any]) -> Callable:
    """An ``on_update`` callback: ``apply(check(handle.value))``; a refused value is answered
    with a message and the widget is set back to ``current()``."""
    def changed(_):
        v = handle.value
        try:
            v = check(v)
        except pihyst.PihystError as e:
            old = current()
            if old != v:
                handle.value = old
            state.notify("Value refused", str(e), error=True)
            return
        apply(v)
    return state.safe(changed)
