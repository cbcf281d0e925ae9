"""The chapter's elementary operators (section 3.1-3.2) and threshold design.

These are whole-signal functions for exploring and teaching; :class:`pihyst.ModifiedPI`
fuses them into one compiled kernel.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelValidationError
from ..validate import signal, vector
from . import _kernels as kernels


def check_thresholds(name: str, t: np.ndarray) -> None:
    """Check ``0 = t_0 < t_1 < ... < t_n`` (eq. 4 and eq. 8)."""
    if t[0] != 0.0:
        raise ModelValidationError(f"`{name}` must start at 0 ({name}_0 = 0); got {t.tolist()}")
    if np.any(np.diff(t) <= 0):
        raise ModelValidationError(f"`{name}` must be strictly increasing; got {t.tolist()}")


def play(x, r: float, y0: float = 0.0) -> np.ndarray:
    """Play (backlash) operator ``H_r[x, y0]``, eq. 1-2.

    Examples
    --------
    >>> play([0.0, 2.0, 1.0], 0.5).tolist()
    [0.0, 1.5, 1.5]
    """
    x = signal(x)
    if not np.isfinite(r) or r < 0:
        raise ModelValidationError(f"`r` must be a finite number >= 0; got {r}")
    out = np.empty((x.size, 1))
    kernels.play_bank(x, np.array([float(r)]), np.array([float(y0)]), out)
    return out[:, 0]


def play_outputs(x, r, y0=None) -> np.ndarray:
    """Outputs of a bank of play operators, shape ``(len(x), len(r))``."""
    x = signal(x)
    r = vector("r", r)
    s = np.zeros_like(r) if y0 is None else vector("y0", y0).copy()
    out = np.empty((x.size, r.size))
    kernels.play_bank(x, r, s, out)
    return out


def pi(x, r, w, y0=None) -> np.ndarray:
    """Prandtl-Ishlinskii operator ``w_h^T H_r[x, y0]``, eq. 4."""
    return play_outputs(x, r, y0) @ vector("w", w)


def deadzone(y, d: float) -> np.ndarray:
    """One-sided dead-zone operator ``S_d[y]``, eq. 7."""
    y = signal(y)
    return y.copy() if d == 0 else np.maximum(y - d, 0.0)


def saturation(y, d, ws) -> np.ndarray:
    """Saturation operator ``w_s^T S_d[y]``, eq. 8 (``d_0 = 0`` is the identity term)."""
    y = signal(y)
    d = vector("d", d)
    out = np.empty((y.size, d.size))
    kernels.deadzone_bank(y, d, out)
    return out @ vector("ws", ws)


def cumulative_slopes(w) -> np.ndarray:
    """Slopes of the loading curve, ``W_i = sum_{j<=i} w_j`` (eq. 6)."""
    return np.cumsum(vector("w", w))


def loading_curve(u, r, w) -> np.ndarray:
    """Initial loading curve ``phi(u) = sum_{j<=i} w_j (u - r_j)`` for ``r_i <= u < r_{i+1}``, eq. 5.

    For inputs beyond ``r_n`` the last slope continues. Negative ``u`` uses the first slope.
    """
    u = np.asarray(u, dtype=float)
    r = vector("r", r)
    w = vector("w", w)
    return np.sum(w * np.maximum(u[..., None] - r, 0.0), axis=-1) + w[0] * np.minimum(u, 0.0)


def thresholds_uniform(input_range: float, n: int) -> np.ndarray:
    """``n`` play thresholds ``r_i = i R / (2 n)``, ``i = 0..n-1``: ``r_{n-1} < R/2``.

    The chapter's design rule (section 3.1): no operator beyond half the input range,
    since a play of threshold ``r`` only moves after an input travel of ``2 r``.
    """
    _check_design(input_range, n)
    return np.arange(n) * (input_range / (2.0 * n))


def thresholds_importance(input_range: float, n: int, *, power: float = 1.5) -> np.ndarray:
    """``n`` thresholds, finer for the first operators: ``r_i = r_max (i/(n-1))^p``.

    ``r_max = (n-1) R / (2 n)`` as for uniform spacing; ``p > 1`` concentrates the
    operators where every reversal uses them (the chapter's "importance" spacing).
    """
    _check_design(input_range, n)
    if not np.isfinite(power) or power < 1:
        raise ModelValidationError(f"`power` must be >= 1; got {power}")
    if n == 1:
        return np.zeros(1)
    r_max = (n - 1) * input_range / (2.0 * n)
    return r_max * (np.arange(n) / (n - 1)) ** power


def deadzone_thresholds_uniform(output_range: float, m: int) -> np.ndarray:
    """``m`` dead-zone thresholds ``d_j = j Y / m``, ``j = 0..m-1``, over an output range ``Y``."""
    _check_design(output_range, m)
    return np.arange(m) * (output_range / m)


def _check_design(span: float, n: int) -> None:
    if not (np.isfinite(span) and span > 0):
        raise ModelValidationError(f"the range must be a positive number; got {span}")
    if int(n) != n or n < 1:
        raise ModelValidationError(f"the number of operators must be a positive integer; got {n}")
