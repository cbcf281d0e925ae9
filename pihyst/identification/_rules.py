"""Automatic rules that warn instead of misfiring (docs/identification.md).

Every automatic choice of :func:`pihyst.fit` is checked after it is made; what looks wrong
becomes a :class:`FitWarning` (a short code and a message with the numbers) in
``FitResult.warnings``, the report, ``--json`` and the workbench's status line:

=========================  ============================================================
``skip-capped``            auto-skip would take more than ``MAX_SKIP_SHARE`` of the record;
                           the fallback rule (:func:`skip_rule`) is used instead
``delay-at-bound``         the estimated delay is at the top of its search range
``creep-refused``          auto creep found a negative weight or a time constant within
                           ``NEAR_PERIODS`` excitation periods: an artefact, refused (no creep)
``creep-negative``         a given creep time constant got a negative weight
``few-periods``            the training window spans fewer than ``MIN_TRAIN_PERIODS`` periods
``no-period``              the input has no clear excitation period: the rules that need
                           one (creep, the delay range, few-periods) say so and stand down
``holdout-beyond-range``   hold-out inputs beyond the training input range (fraction)
``validation-beyond-range`` a validation record's inputs beyond the training range
=========================  ============================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._auto import SKIP_RULE, SKIP_TOLERANCE, auto_skip

__all__ = ["BEYOND_TOLERANCE", "MAX_SKIP_SHARE", "MIN_TRAIN_PERIODS", "NEAR_PERIODS", "FitWarning",
           "beyond_range", "beyond_warning", "skip_rule"]

#: Auto-skip takes at most this share of a record.
MAX_SKIP_SHARE = 0.25
#: A training window shorter than this many excitation periods is warned about.
MIN_TRAIN_PERIODS = 3
#: Auto creep with a time constant under this many excitation periods is refused (a phase term).
NEAR_PERIODS = 10
#: An input counts as beyond the training range when it is outside it by more than this share
#: of the training range.
BEYOND_TOLERANCE = 0.01

FALLBACK_RULE = (f"fallback (the rule would skip more than {100 * MAX_SKIP_SHARE:g} % of the record): "
                 f"the initial rest of the input (until it first moves {100 * SKIP_TOLERANCE:g} % of "
                 f"its range from its first value), at most {100 * MAX_SKIP_SHARE:g} % of the record")


@dataclass(frozen=True)
class FitWarning:
    """A named warning of an automatic rule: ``code`` (short, stable) and ``message`` (numbers)."""

    code: str
    message: str

    def __str__(self) -> str:
        return f"[{self.code}] {self.message}"

    def as_dict(self) -> dict:
        return {"code": self.code, "message": self.message}


def skip_rule(x: np.ndarray, dt: float) -> tuple[int, str, FitWarning | None]:
    """The automatic skip of one record, bounded to :data:`MAX_SKIP_SHARE` of it.

    The rule (:func:`pihyst.identification.auto_skip`) waits until the input has reached both
    extremes. On a record whose amplitude grows, or that rests before its loops, that is most
    of the record; then the skip falls back to the input's initial rest (nothing is learnt while
    the input does not move, and the fit's initial play states, ``y0``, describe the start),
    capped at the same share, and a ``skip-capped`` warning says so.
    """
    n = x.size
    k = auto_skip(x)
    cap = int(MAX_SKIP_SHARE * n)
    if k <= cap:
        return k, SKIP_RULE, None
    span = float(np.ptp(x))
    moved = np.flatnonzero(np.abs(x - x[0]) > SKIP_TOLERANCE * span)
    rest = int(moved[0]) if moved.size else 0
    fallback = min(rest, cap)
    msg = (f"auto-skip would leave out {k} of {n} samples ({k * dt:.4g} of {n * dt:.4g} s, "
           f"{100 * k / n:.3g} %; "
           f"the input reaches both its extremes only then); skipped {fallback} samples "
           f"({fallback * dt:.4g} s) by the fallback rule: the input's initial rest, at most "
           f"{100 * MAX_SKIP_SHARE:g} % of the record. Give the skip to choose another")
    return fallback, FALLBACK_RULE, FitWarning("skip-capped", msg)


def beyond_range(x: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Fraction of ``x`` outside ``[lo, hi]`` by more than :data:`BEYOND_TOLERANCE` of the range,
    and the largest excess as a share of the range."""
    span = max(hi - lo, 1e-300)
    excess = np.maximum(x - hi, lo - x) / span
    frac = float(np.mean(excess > BEYOND_TOLERANCE)) if x.size else 0.0
    return frac, float(max(excess.max(initial=0.0), 0.0))


def beyond_warning(code: str, what: str, x: np.ndarray, lo: float, hi: float) -> FitWarning | None:
    """A warning when inputs of ``what`` go beyond the training input range ``[lo, hi]``."""
    frac, worst = beyond_range(x, lo, hi)
    if frac <= 0:
        return None
    return FitWarning(code, f"{100 * frac:.3g} % of the {what} inputs are beyond the training input range "
                            f"[{lo:.6g}, {hi:.6g}] (by up to {100 * worst:.3g} % of it): the model "
                            "extrapolates there, the score says little about it")
