"""The automatic choices of :func:`pihyst.fit`: the start-up skip, the excitation period and creep.

- Skip (``skip="auto"``): leave out the samples until the input has reached both its minimum
  and its maximum once, within ``SKIP_TOLERANCE`` of its range. Before that the play operators
  still remember the power-up state (a play of threshold ``r`` is wiped out only by a travel of
  ``2 r``), and a real stack is in its power-up transient; after it, the loop no longer depends
  on the unknown initial states.
- Excitation period: the period of the strongest spectral line of the input after the skip.
- Creep (``creep="auto"``): see :func:`creep_plan`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CREEP_RULE",
    "SKIP_RULE",
    "SKIP_TOLERANCE",
    "CreepPlan",
    "auto_skip",
    "creep_plan",
    "excitation_period",
    "pick_tau",
]

#: Fraction of the input range within which the input counts as having reached its extremes.
SKIP_TOLERANCE = 0.02

SKIP_RULE = (f"auto: until the input has reached both its minimum and its maximum once "
             f"(within {100 * SKIP_TOLERANCE:g} % of its range)")

#: Creep operators are used when the training window spans at least this many periods.
MIN_PERIODS = 10
#: ... and when the creep time constant is at least this many periods (else it is a phase term).
MIN_TAU_PERIODS = 5

#: Grid points per octave of the creep time constants tried.
PER_OCTAVE = 8
#: A longer time constant is preferred while its training residual sum of squares is within this
#: fraction of the smallest.
TAU_TOLERANCE = 0.05

CREEP_RULE = (f"auto: one creep operator when the training window spans >= {MIN_PERIODS} excitation "
              f"periods; tau from a log grid over [{MIN_TAU_PERIODS} periods, time to the end of "
              f"training]: the longest whose eq. 10 training residual is within "
              f"{100 * TAU_TOLERANCE:g} % of the smallest (Brent-refined when that is the smallest)")


def pick_tau(taus, rss) -> int:
    """Index of the longest time constant whose residual is within ``TAU_TOLERANCE`` of the best."""
    best = min(rss)
    ok = [i for i, v in enumerate(rss) if v <= (1.0 + TAU_TOLERANCE) * best]
    return max(ok, key=lambda i: taus[i])


def auto_skip(x: np.ndarray, tolerance: float = SKIP_TOLERANCE) -> int:
    """Samples until the input has been within ``tolerance`` of its range of both extremes.

    Returns the index after the later of the two first arrivals (0 for a constant input).
    """
    x = np.asarray(x, dtype=float)
    lo, hi = float(x.min()), float(x.max())
    tol = tolerance * (hi - lo)
    if not hi > lo:
        return 0
    k_hi = int(np.argmax(x >= hi - tol))
    k_lo = int(np.argmax(x <= lo + tol))
    return max(k_hi, k_lo) + 1


def excitation_period(x: np.ndarray, dt: float) -> float | None:
    """The period (s) of the input's strongest spectral line; ``None`` without a clear one.

    A clear line holds at least a quarter of the signal's variance (within +-1 bin of the peak)
    and completes at least two cycles in the record.
    """
    x = np.asarray(x, dtype=float)
    if x.size < 8:
        return None
    e = x - x.mean()
    total = float(e @ e)
    if not total > 0:
        return None
    spec = np.abs(np.fft.rfft(e * np.hanning(e.size))) ** 2
    spec[0] = 0.0
    k = int(np.argmax(spec))
    if k < 2:
        return None
    share = float(spec[max(k - 1, 1) : k + 2].sum() / spec.sum())
    if share < 0.25:
        return None
    # Parabolic interpolation of the peak bin (log spectrum) for a sub-bin frequency.
    peak = float(k)
    if 1 <= k < spec.size - 1 and np.all(spec[k - 1 : k + 2] > 0):
        a, b, c = np.log(spec[k - 1 : k + 2])
        den = a - 2 * b + c
        peak = k + (0.5 * (a - c) / den if den < 0 else 0.0)
    return float(e.size * dt / peak)


@dataclass(frozen=True)
class CreepPlan:
    """What ``creep="auto"`` does: the taus to try (empty: no creep) and why."""

    taus: tuple[float, ...]
    reason: str


def creep_plan(period: float | None, train_span: float, train_end: float) -> CreepPlan:
    """The creep time constants to try for a training window of ``train_span`` s ending at ``train_end``.

    Creep is on when the training window spans at least ``MIN_PERIODS`` excitation periods. The
    candidates are ``PER_OCTAVE`` per octave from ``MIN_TAU_PERIODS`` periods (below that a
    low-pass of the input acts as a phase term of the hysteresis, not creep) up to
    ``train_end``, the time from the record's start (where the creep state starts at 0) to the
    end of training. :func:`pick_tau` chooses among them by the training residual: creep after
    power-up grows about as the logarithm of time, which has no time scale of its own, and the
    training residual hardly tells such time constants apart (on the NTU P-885 record it
    differs by 1 % between 5 s and 20 s, slightly favouring 5 s, while the hold-out error with
    5 s is 40 % larger: a short constant saturates within the window and predicts no further
    drift). So among the time constants that fit the training window about as well as the best
    one, the slowest is kept; a creep with a time constant of its own (a clear minimum of the
    residual) is found as that minimum. The hold-out never enters.
    """
    if period is None:
        return CreepPlan((), "off: the input has no clear excitation period")
    n_periods = train_span / period
    if n_periods < MIN_PERIODS:
        return CreepPlan((), f"off: the training window spans {n_periods:.3g} excitation periods "
                             f"(< {MIN_PERIODS})")
    lo, hi = MIN_TAU_PERIODS * period, train_end
    if hi < lo:
        return CreepPlan((), f"off: the time to the end of training, {train_end:.3g} s, is under "
                             f"{MIN_TAU_PERIODS} excitation periods")
    n = max(1, math.floor(PER_OCTAVE * math.log2(hi / lo) + 1e-9) + 1)
    taus = tuple(float(lo * 2 ** (i / PER_OCTAVE)) for i in range(n))
    if taus[-1] < hi * (1 - 1e-9):
        taus = (*taus, float(hi))
    return CreepPlan(taus, f"auto, on: the training window spans {n_periods:.3g} excitation periods "
                           f"(period {period:.4g} s); tau by the training residual, longest within "
                           f"{100 * TAU_TOLERANCE:g} % of the best")
