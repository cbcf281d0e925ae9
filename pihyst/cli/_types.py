"""Argument types of the command line that every command shares."""

from __future__ import annotations

import argparse
import math

from .._bounds import bounded
from ..errors import PihystError


def float_arg(s: str, what: str, **checks) -> float:
    """``s`` as a finite float within the checks of :func:`pihyst._bounds.bounded`; else the
    argparse error "expected WHAT; got S". Plain Python: parsing a command imports no NumPy."""
    try:
        f = float(s)
        if not math.isfinite(f):
            raise ValueError(s)
        return bounded("value", f, **checks, error=PihystError)
    except ValueError:  # not a number, or out of range (PihystError is a ValueError)
        raise argparse.ArgumentTypeError(f"expected {what}; got {s!r}") from None
