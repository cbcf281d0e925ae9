"""A pure loop delay: fractional delay line and the causal predictor that compensates it.

A piezo bench has a dead time between the command and the measured displacement (D/A, amplifier,
sensor and A/D latencies: about 0.8 ms on the simulated bench, 10-20 ms on the real records). A
pure delay carries no memory and commutes with rate-independent hysteresis, so pihyst models it as
its own parameter ``delay`` (seconds, fractional) instead of letting the play operators absorb it
as false memory (docs/delay-and-creep.md).

- :func:`delayed` shifts a signal late by ``delay`` seconds. A fractional delay is linear
  interpolation between the two neighbouring samples (a two-tap FIR: exact for signals linear
  between samples, gain ``|cos(pi f T)|``-like roll-off well above the bandwidth of interest).
  Before the first sample the signal is taken to have held its first value (or the given
  history), so a delay line in a streaming loop starts from rest.
- :func:`predict_ahead` is the compensator a feedforward controller needs: it advances the
  desired trajectory by ``delay`` using only past and present samples, so the command does not
  depend on the future. It is second-order (quadratic) extrapolation through the last three
  samples, with ``q = delay / T``::

      zhat(k) = (q+1)(q+2)/2 z(k) - q(q+2) z(k-1) + q(q+1)/2 z(k-2)
              = z(k) + q d1(k) + q(q+1)/2 (d1(k) - d1(k-1)),   d1(k) = z(k) - z(k-1)

  The second form (Newton's backward differences) is the one computed: it returns a constant
  exactly. It is exact for polynomials of degree <= 2; its error is the Lagrange remainder,
  at most ``q(q+1)(q+2)/6 T^3 max |z'''|``. At 1 kHz and a delay of 0.893 ms (q = 0.893,
  the bench's delay as estimated from a 10 Hz record with inner loops) its gain error at 19 Hz
  is +0.023 %, against +1.2 % for the first-order extrapolation ``z(k) + q d1(k)`` it replaced
  (0.056 um rms on a 12.5 um p-p sine by itself).
  The trade-off: it amplifies the high-frequency content of the desired trajectory (noise,
  steps, sharp corners) more. Its gain at the Nyquist frequency is
  ``(q+1)(q+2)/2 + q(q+2) + q(q+1)/2 = 1 + 4q + 2q^2`` against ``1 + 2q`` for first order:
  6.22 against 2.8 at q = 0.9, and 49 against 9 at q = 4 (the NTU record's delay is about 4
  samples), so a desired trajectory should be smooth at the sample scale (filter a measured
  one first).
  Its history is the two samples before the first, ``(z(-2), z(-1))``; missing history is
  ``z(0)`` (the trajectory at rest before it starts), so a signal constant from rest is
  returned unchanged and a run from rest starts with ``zhat(0) = z(0)``.
  :func:`predictor_history` gives the history the next chunk needs, so chunked calls equal one
  call on the whole signal.
  ``order=1`` gives the first-order extrapolation instead, for desired trajectories made of
  straight segments (triangles, linear motion): it is exact on them between corners, where the
  second-order one overshoots each corner by ``q(q+1)/2`` times the change of slope per sample
  (on ``table5``'s 8 Hz triangle: 0.127 um rms and 0.70 um max with second order, 0.098 and
  0.39 with first order). The inverse models and the C export always use second order; the
  controllers (:mod:`pihyst.experiments`) take a ``predictor`` name from :data:`PREDICTORS`.

``delay = 0`` returns the input unchanged (the same array values, bit for bit).

The delay is bounded (:func:`max_delay`): at most :data:`MAX_DELAY_S` seconds and at most
:data:`MAX_DELAY_SAMPLES` sample periods, whichever is smaller. The real records' delays are
10-20 ms; a delay line keeps one sample per period of delay, so without a bound a typo (1e6 s
for 1e-6 s) asks for gigabytes per evaluation, and in a C header for a static state of that size.
At 1 kHz the bound is 1 s (1000 samples); at 1 MHz it is 65.5 ms (65536 samples).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ModelValidationError
from ..validate import number

__all__ = [
    "MAX_DELAY_S", "MAX_DELAY_SAMPLES", "PREDICTORS", "PREDICTOR_HISTORY", "DelayLine", "check_delay",
    "delayed", "history_length", "max_delay", "predict_ahead", "predictor_history", "split_delay",
]

#: Number of past samples :func:`predict_ahead` uses (and a run state keeps for it).
PREDICTOR_HISTORY = 2


#: Longest loop delay in seconds (module notes).
MAX_DELAY_S = 1.0
#: Longest loop delay in sample periods (module notes).
MAX_DELAY_SAMPLES = 65536


def max_delay(dt: float) -> float:
    """The longest delay (s) a model with sample period ``dt`` accepts (module notes)."""
    return min(MAX_DELAY_S, MAX_DELAY_SAMPLES * float(dt))


def check_delay(delay, dt: float | None = None, *, error=ModelValidationError) -> float:
    """``delay`` as a float number of seconds >= 0, at most :func:`max_delay` of ``dt``.

    Without ``dt`` only :data:`MAX_DELAY_S` is checked.
    """
    d = number("delay", delay, nonneg=True, error=error)
    hi = MAX_DELAY_S if dt is None else max_delay(dt)
    if d > hi:
        per = "" if dt is None else f" and {MAX_DELAY_SAMPLES} samples of dt = {float(dt):g} s"
        raise error(
            f"`delay` must be at most {hi:g} s (the bound is {MAX_DELAY_S:g} s{per}); got {delay!r}. "
            "Give the loop delay in seconds (for example 0.015 for 15 ms)"
        )
    return d


def split_delay(delay: float, dt: float) -> tuple[int, float]:
    """Whole samples ``L`` and fraction ``f`` in [0, 1) with ``delay = (L + f) dt``.

    A delay within 1e-9 samples of a whole number is taken as whole, so an integer lag given in
    seconds (``lag * dt``) is applied as an exact shift.
    """
    q = check_delay(delay, dt) / dt
    L = round(q)
    if abs(q - L) > 1e-9:
        L = math.floor(q)
    return int(L), float(max(q - L, 0.0))


def history_length(delay: float, dt: float) -> int:
    """Number of past samples a delay line must keep (``L + 1`` when fractional, ``L`` if whole)."""
    L, f = split_delay(delay, dt)
    return L + (1 if f > 0 else 0)


def delayed(x: np.ndarray, delay: float, dt: float, history: np.ndarray | None = None) -> np.ndarray:
    """``x`` delayed by ``delay`` seconds: ``x(t - delay)`` on the same sample grid.

    Parameters
    ----------
    x : 1-D signal.
    delay, dt : delay and sample period, seconds.
    history : the ``history_length(delay, dt)`` samples before ``x[0]``, oldest first; default:
        ``x[0]`` repeated (the signal at rest before the record).
    """
    x = np.asarray(x, dtype=float)
    if delay == 0.0:
        return x
    L, f = split_delay(delay, dt)
    h = history_length(delay, dt)
    if h == 0:
        return x
    if history is None:
        history = np.full(h, x[0] if x.size else 0.0)
    ext = np.concatenate([np.asarray(history, dtype=float).reshape(-1)[-h:], x])
    n = x.size
    # ext[h + k] is x[k]; x(k - L) is ext[h + k - L], x(k - L - 1) is ext[h + k - L - 1].
    a = ext[h - L : h - L + n]
    if f == 0.0:
        return a.copy()
    b = ext[h - L - 1 : h - L - 1 + n]
    return (1.0 - f) * a + f * b


class DelayLine:
    """Streaming form of :func:`delayed`: feed chunks or samples, get the delayed signal.

    Chunked and whole-signal use give identical outputs.
    """

    __slots__ = ("_dt", "_h", "_hist", "delay")

    def __init__(self, delay: float, dt: float, history: np.ndarray | None = None):
        self._dt = float(dt)
        self.delay = check_delay(delay, self._dt)
        self._h = history_length(self.delay, self._dt)
        self._hist = None if history is None else np.asarray(history, dtype=float).reshape(-1)[-self._h :]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self._h == 0 or x.size == 0:
            return x
        if self._hist is None:
            self._hist = np.full(self._h, x[0])
        out = delayed(x, self.delay, self._dt, self._hist)
        self._hist = np.concatenate([self._hist, x])[-self._h :]
        return out

    @property
    def history(self) -> np.ndarray | None:
        """The last samples seen, oldest first (``None`` before the first)."""
        return None if self._hist is None else self._hist.copy()


def _predictor_pair(previous, first: float) -> np.ndarray:
    """``previous`` as the array ``[z(-2), z(-1)]`` (see :func:`predict_ahead`)."""
    if previous is None:
        return np.array([first, first])
    h = np.asarray(previous, dtype=float).reshape(-1)
    if h.size == 1:
        h = np.array([h[0], h[0]])
    if h.size != PREDICTOR_HISTORY or not np.all(np.isfinite(h)):
        raise ModelValidationError(
            f"`previous` must be None, z(-1), or the two finite samples (z(-2), z(-1)) before the "
            f"first, oldest first; got {h.tolist()}"
        )
    return h


#: The predictors :func:`predict_ahead` offers, by polynomial order.
PREDICTORS = {"second-order": 2, "first-order": 1}


def predict_ahead(z: np.ndarray, delay: float, dt: float, previous=None, order: int = 2) -> np.ndarray:
    """The causal estimate of ``z(t + delay)``: second-order (quadratic) extrapolation.

    ``zhat(k) = z(k) + q d1(k) + q (q+1)/2 (d1(k) - d1(k-1))`` with ``q = delay / dt`` and
    ``d1(k) = z(k) - z(k-1)``: the parabola through ``z(k-2), z(k-1), z(k)`` evaluated ``q``
    samples ahead (module notes). Only past and present samples are used, so changing a future
    sample never changes an earlier prediction. ``delay = 0`` returns ``z`` itself.

    Parameters
    ----------
    z : 1-D signal.
    delay, dt : delay and sample period, seconds.
    previous : the samples before ``z[0]``: ``None`` (the trajectory at rest at ``z(0)``: both
        are ``z(0)``), the pair ``(z(-2), z(-1))`` oldest first (:func:`predictor_history` of
        the previous chunk), or one number ``z(-1)``, taken as at rest there (``z(-2) = z(-1)``).
    order : 2 (default) or 1: ``order=1`` drops the curvature term, ``zhat(k) = z(k) + q d1(k)``
        (first-order extrapolation: exact on straight lines, no overshoot after a corner of a
        piecewise-linear trajectory, but a gain error of about ``q(q+1)/2 (omega T)^2`` on a
        sine; module notes).
    """
    z = np.asarray(z, dtype=float)
    if order not in (1, 2):
        raise ModelValidationError(f"the predictor's `order` must be 1 or 2; got {order!r}")
    if delay == 0.0 or z.size == 0:
        return z
    q = check_delay(delay, dt) / dt
    ext = np.concatenate([_predictor_pair(previous, z[0]), z])
    p1 = ext[1:-1]  # z(k-1)
    d1 = z - p1
    if order == 1:
        return z + q * d1
    d0 = p1 - ext[:-2]  # z(k-1) - z(k-2)
    return z + q * d1 + (q * (q + 1.0) / 2.0) * (d1 - d0)


def predictor_history(z: np.ndarray, previous=None) -> np.ndarray | None:
    """The history :func:`predict_ahead` needs after ``z``: ``[z(n-2), z(n-1)]``, oldest first.

    ``previous`` is the history before ``z`` (as in :func:`predict_ahead`); with an empty ``z``
    it is returned as a pair (``None`` stays ``None``).
    """
    z = np.asarray(z, dtype=float).reshape(-1)
    if z.size == 0:
        return None if previous is None else _predictor_pair(previous, 0.0)
    return np.concatenate([_predictor_pair(previous, z[0]), z])[-PREDICTOR_HISTORY:]
