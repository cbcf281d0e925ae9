"""The loop delay of a record: coarse-to-fine scan of the identification residual, and its uncertainty.

:func:`pihyst.fit` with ``delay="auto"`` calls :func:`scan_delay` with a function that, for a
candidate delay ``q`` (in samples, fractional), builds the play (and creep) regressors of the
input delayed by ``q`` once and solves the linear stage (eq. 10) on a fixed window of output
samples, returning that fit's equation-error residual. The estimate minimises the residual
sum of squares ``RSS(q)``:

1. a coarse grid of whole samples over ``[lo, hi]`` (about 16 points);
2. halving steps around the best point down to one sample;
3. bounded Brent minimisation over the neighbouring samples ``[q - 1, q + 1]`` to 0.01 sample
   (fractional delays are linear interpolation, :func:`pihyst.model.delayed`).

Uncertainty: near its minimum ``RSS(q) ~ RSS_0 + a (q - q_0)^2`` with ``a = J^T J``, the
sensitivity of the residual to the delay, so for white residuals of variance
``s^2 = RSS_0 / (N - p)`` the standard error is ``s / sqrt(a)``. ``a`` is the curvature of a
parabola fitted to the evaluated points within 1.5 samples of the minimum. The residuals of a
hysteresis fit are far from white (model error is smooth), so the variance is multiplied by
``(1 + rho) / (1 - rho)``, ``rho`` the lag-one autocorrelation of the residual at the minimum:
the effective number of independent samples of an AR(1) sequence is ``N (1 - rho) / (1 + rho)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_function
from ..errors import PihystError
from ..model._delay import MAX_DELAY_S, MAX_DELAY_SAMPLES, max_delay

minimize_scalar = lazy_function("scipy.optimize", "minimize_scalar")

__all__ = ["RECORD_FRACTION", "DelayEstimate", "check_fit_delay", "delay_bound", "scan_delay", "uncertainty"]

#: A fitted delay is at most this fraction of the shortest record's duration: beyond it, the
#: aligned record loses most of its samples and a delay of a whole period cannot be told from 0.
RECORD_FRACTION = 0.25


def delay_bound(dt: float, n_samples: int) -> float:
    """The longest delay (s) a fit accepts: :func:`pihyst.model._delay.max_delay`, and at most
    :data:`RECORD_FRACTION` of a record of ``n_samples`` samples."""
    return min(max_delay(dt), RECORD_FRACTION * n_samples * dt)


def check_fit_delay(delay: float, dt: float, n_samples: int, *, name: str = "delay") -> float:
    """``delay`` (s) if it is within :func:`delay_bound`, else :class:`PihystError` naming the bound."""
    hi = delay_bound(dt, n_samples)
    if delay > hi:
        raise PihystError(
            f"`{name}` must be at most {hi:.6g} s: the smaller of {MAX_DELAY_S:g} s, {MAX_DELAY_SAMPLES} "
            f"samples of dt = {dt:g} s and a quarter of the {n_samples}-sample record "
            f"({RECORD_FRACTION * n_samples * dt:.6g} s); got {delay!r} s ({delay / dt:.6g} samples)"
        )
    return delay


@dataclass(frozen=True)
class DelayEstimate:
    """The delay in samples, its standard uncertainty (samples) and the scan's evaluations."""

    samples: float
    uncertainty: float
    evaluations: int
    grid: tuple  # ((q, rss), ...) every evaluated candidate, in evaluation order


def uncertainty(points: dict[float, float], q0: float, resid: np.ndarray, n_params: int) -> float:
    """Standard uncertainty of ``q0`` (samples) from the curvature of ``RSS(q)`` (module docstring)."""
    near = sorted((q, s) for q, s in points.items() if abs(q - q0) <= 1.5)
    if len(near) < 3:
        return math.nan
    q = np.array([p[0] for p in near]) - q0
    s = np.array([p[1] for p in near])
    a = np.polyfit(q, s, 2)[0]
    if not a > 0:
        return math.inf
    n = resid.size
    sigma2 = float(resid @ resid) / max(n - n_params, 1)
    e = resid - resid.mean()
    den = float(e @ e)
    rho = float(e[1:] @ e[:-1]) / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.999)
    return float(math.sqrt(sigma2 / a * (1.0 + rho) / (1.0 - rho)))


def scan_delay(evaluate: Callable[[float], tuple[float, np.ndarray]], lo: int, hi: int, *,
               n_params: int, progress: Callable[[float], None] | None = None) -> DelayEstimate:
    """Minimise ``evaluate(q)[0]`` (the RSS) over delays ``q`` in ``[lo, hi]`` samples.

    ``evaluate`` returns ``(rss, residual vector)``; ``n_params`` is the number of parameters of
    the linear stage (for the residual variance).
    """
    cache: dict[float, tuple[float, np.ndarray]] = {}
    total = 16 + 2 * max(1, math.ceil(math.log2(max(hi - lo, 1) / 16 + 1))) + 22

    def f(q: float) -> float:
        q = float(q)
        if q not in cache:
            cache[q] = evaluate(q)
            if progress is not None:
                progress(min(len(cache) / total, 1.0))
        return cache[q][0]

    step = max(1, math.ceil((hi - lo) / 16))
    grid = list(range(lo, hi + 1, step))
    if grid[-1] != hi:
        grid.append(hi)
    best = min(grid, key=f)
    while step > 1:
        step = max(1, step // 2)
        best = min([c for c in (best - step, best, best + step) if lo <= c <= hi], key=f)
    for c in (best - 1, best + 1):
        if lo <= c <= hi:
            f(c)
    a, b = max(lo, best - 1), min(hi, best + 1)
    if b > a:
        minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 0.01})
    q0 = min(cache, key=lambda q: cache[q][0])
    # Points for the curvature: a symmetric pair around the minimum if the scan did not give any.
    for qc in (q0 - 0.5, q0 + 0.5):
        if lo <= qc <= hi:
            f(qc)
    u = uncertainty({q: v[0] for q, v in cache.items()}, q0, cache[q0][1], n_params)
    if progress is not None:
        progress(1.0)
    return DelayEstimate(samples=q0, uncertainty=u, evaluations=len(cache),
                         grid=tuple((q, v[0]) for q, v in cache.items()))
