"""Hysteresis plus an output lag from records at several rates (docs/output-lag.md).

The lag (docs eq. L1) is linear and sits after the hysteresis, so for a candidate time constant
``tau`` each record's measured output is taken back through it exactly (docs eq. L2,
:func:`pihyst.model.lag_inverse`) and the rate-independent joint fit of :mod:`pihyst.rate._records`
(structure, delay, skip and creep by :func:`pihyst.fit` on the slowest record, then the joint
output-error refinement over all records) is run on those outputs. The model is that fit with the
lag appended; its in-sample error is the forward model's (lag included) against the measured
outputs. ``tau`` is chosen by that in-sample error: a log grid from ``T / 4`` to half the
shortest excitation period of the records (at most 50 samples), then a bounded refinement
between the grid neighbours of the best point. Whether the block is *used* is
not decided here: :mod:`pihyst.rate._records` scores it by leave-one-rate-out, as the rate terms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import cast

import numpy as np

from .._lazy import lazy_function
from ..identification._auto import excitation_period
from ..model._lag import Lag, lag_inverse
from ..model._modified import ModifiedPI

minimize_scalar = lazy_function("scipy.optimize", "minimize_scalar")

__all__ = ["GRID_POINTS", "lag_grid", "search_tau"]

#: Points of the log grid of candidate time constants.
GRID_POINTS = 8

#: The longest candidate time constant, in samples.
MAX_TAU_SAMPLES = 50


def lag_grid(xs: Sequence[np.ndarray], dt: float) -> np.ndarray:
    """Candidate time constants (s): ``GRID_POINTS`` log-spaced from ``dt / 4`` to half the shortest
    excitation period ``P`` among the inputs ``xs`` (a lag of ``P / 2`` turns the phase at ``1 / P``
    by 72 degrees and halves the amplitude: beyond it the record is mostly lag), at most
    ``MAX_TAU_SAMPLES`` samples."""
    hi = MAX_TAU_SAMPLES * dt
    for x in xs:
        period = excitation_period(np.asarray(x, dtype=float), dt)
        if period is not None:
            hi = min(hi, period / 2.0)
    lo = dt / 4.0
    hi = max(hi, 4.0 * lo)
    return np.geomspace(lo, hi, GRID_POINTS)


def search_tau(evaluate, grid: np.ndarray) -> tuple[float, float, object]:
    """The time constant of lowest ``evaluate(tau) -> (cost, payload)`` on ``grid``, refined.

    Returns ``(tau, cost, payload)``. The refinement (bounded, on ``log tau``) runs between the
    grid neighbours of an interior minimum and is kept only when it lowers the cost.
    """
    memo: dict[float, tuple[float, object]] = {}

    def ev(tau: float) -> tuple[float, object]:
        if tau not in memo:
            memo[tau] = evaluate(tau)
        return memo[tau]

    costs = [ev(float(t))[0] for t in grid]
    k = int(np.argmin(costs))
    best = float(grid[k])
    if 0 < k < grid.size - 1:
        lo, hi = math.log(grid[k - 1]), math.log(grid[k + 1])
        sol = minimize_scalar(lambda u: ev(math.exp(u))[0], bounds=(lo, hi), method="bounded",
                              options={"xatol": 0.05, "maxiter": 6})
        if sol.fun < costs[k]:
            best = float(math.exp(sol.x))
    cost, payload = ev(best)
    return best, cost, payload


def delagged(recs: list, tau: float, dt: float) -> list:
    """The records with each measured output taken back through a lag of ``tau`` (docs eq. L2)."""
    a = Lag(tau).pole(dt)
    return [replace(r, z=lag_inverse(r.z, a)) for r in recs]


def with_lag(model: ModifiedPI, tau: float) -> ModifiedPI:
    """``model`` with the output lag of time constant ``tau`` appended."""
    return cast(ModifiedPI, model.replace(lag=Lag(tau)))
