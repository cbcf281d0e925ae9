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


def box_text(v: float) -> str:
    """A number as a text box shows it: the shortest text that reads back as the same float
    (a value set in the box and read again never changes)."""
    return repr(float(v))


def parse(label: str, v: Any, *, example: str = "0.5") -> Any:
    """A number typed in a text box: text is read as a float, and text that is no number is
    refused aloud with the box's label and what to type (a viser number box would silently
    empty itself instead, sending nothing). Other values pass through for :func:`number`."""
    if isinstance(v, str):
        s = v.strip()
        try:
            return float(s)
        except ValueError:
            raise InputRefused(f"{label}: type a number (for example {example}); got "
                               f"{s[:40]!r}") from None
    return v


def number_box(state: TabState, handle, check: Callable[[float], Any], apply: Callable[[Any], None],
               current: Callable[[], str] | None = None, *, example: str = "0.5") -> None:
    """Wire the text box ``handle`` that holds a number: its text is :func:`parse`-d, checked
    by ``check`` and passed to ``apply``; refused text is answered with a message naming the
    box and the box shows ``current()`` again (default: the last text it accepted)."""
    last = {"text": handle.value}

    def checked(v):
        return check(parse(handle.label, v, example=example))

    def applied(v):
        last["text"] = handle.value
        apply(v)

    handle.on_update(guard(state, handle, checked, applied, current or (lambda: last["text"])))


#: Digits a slider's number box shows unclipped: viser 1.1.1 draws it 3 rem wide (about 34 px of
#: text at its font), room for four digits, a minus sign and a point, or five digits unsigned.
BOX_DIGITS = 4
#: Arrow-key presses that move a parameter slider across its whole range (one press is 0.5 %).
SLIDER_STEPS = 200


def box_decimals(lo: float, hi: float) -> int:
    """Decimals a slider over ``[lo, hi]`` shows: as many as fit its number box
    (:data:`BOX_DIGITS`, one more when it cannot be negative) and at least enough for three
    significant digits of its largest magnitude (0 to 7)."""
    top = max(abs(lo), abs(hi))
    if top <= 0 or not math.isfinite(top):
        return 3
    e = math.floor(math.log10(top))
    fit = BOX_DIGITS + (lo >= 0) - max(1, e + 1)
    return int(min(7, max(0, fit, 2 - e)))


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
