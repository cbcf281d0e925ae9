"""The lag between a record's input and output: the typed value and the alignment it implies.

Temporary home: these two functions are to be replaced by ``pihyst.alignment.parse_lag`` and
``pihyst.alignment.align`` when that module exists; nothing else in the app handles lags.
"""

from __future__ import annotations

import re

import numpy as np

import pihyst


def parse_lag(value: str) -> int | str:
    """The lag typed in the *Lag (samples or auto)* box: a whole number of samples or ``"auto"``."""
    text = value.strip().lower()
    if text == "auto":
        return "auto"
    if re.fullmatch(r"\d+", text):
        return int(text)
    raise pihyst.DataError(f"lag must be a whole number of samples or 'auto'; got {text!r}")


def align(x: np.ndarray, z: np.ndarray, lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Input and output with the output delayed by ``lag`` samples cut to match."""
    return (x[: x.size - lag], z[lag:]) if lag else (x, z)
