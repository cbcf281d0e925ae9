"""The output-dynamics block: a first-order lag after the hysteresis (docs/output-lag.md).

A piezo stage's amplifier, sensor or mechanics can add linear dynamics after the hysteresis.
Its first-order form, with time constant ``tau`` and unit DC gain (so the hysteresis keeps its
static meaning), is ``tau dz/dt = y - z`` with ``y`` the hysteresis output. Discretised exactly
for the sample period ``T`` with the input held at ``y(k)`` over the sample that ends at ``kT``
(the same rule as the creep operators of docs/delay-and-creep.md)::

    z(k) = a z(k-1) + (1 - a) y(k),        a = exp(-T / tau)                    (docs eq. L1)

and before the first sample the output has rested at the first hysteresis output, so ``z(0) =
y(0)`` (taken exactly, not through the rounding of eq. L1). Its inverse is exact and causal, with
no future sample needed::

    y(k) = (z(k) - a z(k-1)) / (1 - a)                                          (docs eq. L2)

The inverse is a high-pass: its gain at frequency ``f`` is ``|1 - a e^{-i 2 pi f T}| / (1 - a)``,
1 at DC and ``(1 + a) / (1 - a)`` at the Nyquist frequency, so white noise on a desired
trajectory is amplified by ``sqrt((1 + a^2) / (1 - a)^2)`` rms (``a = 0.37``, ``tau = T``: 1.7;
``a = 0.9``, ``tau = 9.5 T``: 13.5). A model with a lag runs it inside its compiled loop
(:mod:`pihyst.model._kernels`); the functions here are the reference forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelValidationError
from ..validate import number

__all__ = ["Lag", "check_lag", "lag_filter", "lag_inverse", "noise_gain"]


@dataclass(frozen=True)
class Lag:
    """A first-order output lag with time constant ``tau`` (s) and unit DC gain (docs eq. L1).

    Examples
    --------
    >>> lag = Lag(tau=2e-3)
    >>> round(lag.pole(1e-3), 6)
    0.606531
    """

    tau: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau", number("lag tau", self.tau, positive=True))

    @property
    def order(self) -> int:
        """The order of the block (1)."""
        return 1

    def pole(self, dt: float) -> float:
        """``a = exp(-dt / tau)`` of docs eq. L1."""
        return math.exp(-float(dt) / self.tau)

    def to_dict(self) -> dict:
        """The model-file form, ``{"tau": ...}``."""
        return {"tau": self.tau}


def check_lag(lag) -> Lag | None:
    """``lag`` if it is ``None`` or a :class:`Lag`, else :class:`ModelValidationError`."""
    if lag is None or isinstance(lag, Lag):
        return lag
    raise ModelValidationError(f"`lag` must be a pihyst.model.Lag or None; got {type(lag).__name__}")


def lag_filter(y, a: float, prev: float = math.nan) -> np.ndarray:
    """Docs eq. L1 on a whole signal ``y`` (reference loop); ``prev`` is ``z(-1)`` (NaN: at rest)."""
    y = np.asarray(y, dtype=float)
    out = np.empty_like(y)
    p = float(prev)
    for k, yk in enumerate(y):
        p = yk if p != p else a * p + (1.0 - a) * yk
        out[k] = p
    return out


def lag_inverse(z, a: float, prev: float = math.nan) -> np.ndarray:
    """Docs eq. L2 on a whole desired signal ``z`` (vectorised, the compiled loop's arithmetic);
    ``prev`` is ``z(-1)`` (NaN: at rest, ``z(-1) = z(0)``)."""
    z = np.asarray(z, dtype=float)
    if z.size == 0:
        return z.copy()
    before = np.empty_like(z)
    before[0] = z[0] if math.isnan(prev) else prev
    before[1:] = z[:-1]
    out = (z - a * before) / (1.0 - a)
    if math.isnan(prev):
        out[0] = z[0]  # at rest before the first sample
    return out


def noise_gain(a: float) -> float:
    """The rms amplification of white noise by docs eq. L2: ``sqrt(1 + a^2) / (1 - a)``."""
    return math.sqrt(1.0 + a * a) / (1.0 - a)
