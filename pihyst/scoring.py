"""How well a model's output matches a measured record: rmse, max error, % of the output range.

The workbench scores the model on screen against the loaded data with every change; the
figures are the ones :func:`pihyst.fit` reports for its training window (``FitResult``).

Examples
--------
>>> s = score([0.0, 1.0, 2.0, 4.0], [0.0, 1.0, 2.5, 4.0])
>>> round(s.rmse, 4), s.max_error, s.max_error_pct
(0.25, 0.5, 12.5)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import DataError
from .validate import integer, signal

__all__ = ["Score", "score"]


@dataclass(frozen=True)
class Score:
    """Errors of ``predicted - measured`` over the scored samples.

    ``rmse`` and ``max_error`` in the output's units; ``output_range`` the measured output's
    peak-to-peak over the scored samples; ``*_pct`` relative to it; ``n`` samples scored.
    """

    rmse: float
    max_error: float
    output_range: float
    n: int

    @property
    def rmse_pct(self) -> float:
        return 100.0 * self.rmse / self.output_range if self.output_range > 0 else float("nan")

    @property
    def max_error_pct(self) -> float:
        return 100.0 * self.max_error / self.output_range if self.output_range > 0 else float("nan")


def score(measured, predicted, *, skip: int = 0) -> Score:
    """Score ``predicted`` against ``measured`` from sample ``skip`` on.

    Raises
    ------
    DataError
        When the arrays differ in length, hold non-finite values, or ``skip`` leaves nothing.
    """
    z = signal(measured, name="`measured`", error=DataError)
    p = signal(predicted, name="`predicted`", error=DataError)
    if z.shape != p.shape:
        raise DataError(f"`measured` and `predicted` differ in length: {z.size} and {p.size}")
    k = integer("skip", skip, minimum=0, error=DataError)
    if k >= z.size:
        raise DataError(f"skip = {k} samples leaves nothing of a {z.size}-sample record to score")
    e = p[k:] - z[k:]
    return Score(rmse=float(np.sqrt(np.mean(e**2))), max_error=float(np.max(np.abs(e))),
                 output_range=float(np.ptp(z[k:])), n=int(e.size))
