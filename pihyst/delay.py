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
  desired trajectory by ``delay`` using only past and present samples (first-order linear
  extrapolation, ``z(k) + (delay/T) (z(k) - z(k-1))``), so the command does not depend on the
  future.

``delay = 0`` returns the input unchanged (the same array values, bit for bit).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ModelValidationError
from .validate import number

__all__ = ["DelayLine", "check_delay", "delayed", "history_length", "predict_ahead", "split_delay"]


def check_delay(delay) -> float:
    """``delay`` as a float number of seconds >= 0."""
    return number("delay", delay, nonneg=True, error=ModelValidationError)


def split_delay(delay: float, dt: float) -> tuple[int, float]:
    """Whole samples ``L`` and fraction ``f`` in [0, 1) with ``delay = (L + f) dt``.

    A delay within 1e-9 samples of a whole number is taken as whole, so an integer lag given in
    seconds (``lag * dt``) is applied as an exact shift.
    """
    q = check_delay(delay) / dt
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
        self.delay = check_delay(delay)
        self._dt = float(dt)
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


def predict_ahead(z: np.ndarray, delay: float, dt: float, previous: float | None = None) -> np.ndarray:
    """The causal estimate of ``z(t + delay)``: first-order linear extrapolation.

    ``zhat(k) = z(k) + (delay / dt) (z(k) - z(k-1))``; ``previous`` is ``z(-1)`` (default
    ``z(0)``: the trajectory at rest before it starts). Only past and present samples are used,
    so changing a future sample never changes an earlier prediction.
    """
    z = np.asarray(z, dtype=float)
    if delay == 0.0 or z.size == 0:
        return z
    q = check_delay(delay) / dt
    prev = np.empty_like(z)
    prev[0] = z[0] if previous is None else float(previous)
    prev[1:] = z[:-1]
    return z + q * (z - prev)
