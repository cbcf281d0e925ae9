"""Creep operators: first-order low-pass filters of the input, weighted into the play output.

After a step of the input a piezo stack keeps drifting for tens of seconds, roughly as the
logarithm of time (creep). A few first-order low-pass operators of the input, each with a time
constant well above the excitation period,

    c_j(k) = a_j c_j(k-1) + (1 - a_j) x(k),     a_j = exp(-T / tau_j),

added to the play output with weights ``w_j`` (``y = w_h^T H_r[x] + w_c^T c``), model that drift
with weights that are linear in the data, so they are identified in the same least squares as the
play weights (docs/delay-and-creep.md). The creep states start at 0, the de-energised stack; at
rest at an input ``x`` they settle at ``x``.

A creep operator adds ``w_j (1 - a_j)`` to the slope of the model at every sample, so the
model stays invertible when every play slope plus the sum of these terms is positive; the
inverse solves one sample at a time (:func:`per_sample_gain`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._jit import njit  # numba's, with a record of what is compiled
from ..errors import ModelValidationError
from ..validate import vector
from ._kernels import _play_sum_step, _saturation, creep_advance, creep_memory, creep_update

__all__ = ["Creep", "check_creep", "lowpass_bank", "per_sample_gain"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Creep:
    """Time constants ``tau`` (s) and weights ``w`` of the creep operators, and their states ``c0``."""

    tau: np.ndarray
    w: np.ndarray
    c0: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        tau = vector("creep tau", self.tau)
        w = vector("creep w", self.w)
        c0 = np.zeros_like(tau) if self.c0 is None else vector("creep c0", self.c0)
        if not (tau.size == w.size == c0.size):
            raise ModelValidationError(
                f"creep `tau`, `w` and `c0` must have the same length; got {tau.size}, {w.size}, {c0.size}"
            )
        if np.any(tau <= 0):
            raise ModelValidationError(f"creep time constants `tau` must be > 0 s; got {tau.tolist()}")
        for name, v in (("tau", tau), ("w", w), ("c0", c0)):
            object.__setattr__(self, name, _frozen(v))

    @property
    def size(self) -> int:
        return int(self.tau.size)

    def poles(self, dt: float) -> np.ndarray:
        """``a_j = exp(-dt / tau_j)``."""
        return np.exp(-float(dt) / self.tau)

    def to_dict(self) -> dict:
        d = {"tau": self.tau.tolist(), "w": self.w.tolist()}
        if np.any(self.c0 != 0):
            d["c0"] = self.c0.tolist()
        return d


def check_creep(creep) -> Creep | None:
    """``creep`` if it is ``None`` or a :class:`Creep`, else :class:`ModelValidationError`."""
    if creep is None or isinstance(creep, Creep):
        return creep
    raise ModelValidationError(
        f"`creep` must be None or a pihyst.model.Creep(tau, w, c0); got {type(creep).__name__}"
    )


@njit(cache=True)
def _lowpass(x: np.ndarray, a: float, c0: float, out: np.ndarray) -> None:
    """``c(k) = a c(k-1) + (1 - a) x(k)`` from ``c(-1) = c0`` into ``out`` (docs/delay-and-creep.md).

    The same operations in the same order as SciPy's ``lfilter([1 - a], [1, -a], x, zi=[a c0])``
    (direct form II transposed: ``y = z + b0 x`` then ``z = a y``), so the bits are the same
    (tests/test_creep.py); compiled here, it spares every process the ~1 s import of
    ``scipy.signal`` (which imports ``scipy.stats``).
    """
    b0 = 1.0 - a
    z = a * c0
    for k in range(x.size):
        y = z + b0 * x[k]
        out[k] = y
        z = a * y


def lowpass_bank(x: np.ndarray, tau: np.ndarray, dt: float, c0: np.ndarray | None = None) -> tuple:
    """Outputs of the low-pass operators on ``x``: array ``(n, len(tau))`` and the final states."""
    x = np.asarray(x, dtype=float)
    tau = np.asarray(tau, dtype=float).reshape(-1)
    c0 = np.zeros(tau.size) if c0 is None else np.asarray(c0, dtype=float).reshape(-1)
    out = np.empty((x.size, tau.size))
    last = c0.copy()
    for j, t in enumerate(tau):
        a = float(np.exp(-dt / t))
        if x.size:
            _lowpass(x, a, float(c0[j]), out[:, j])  # written in place (a strided column)
            last[j] = out[-1, j]
    return out, last


def per_sample_gain(creep: Creep | None, dt: float) -> float:
    """``sum_j w_j (1 - a_j)``: what the creep adds to the model's slope within one sample."""
    if creep is None or creep.size == 0:
        return 0.0
    return float(np.sum(creep.w * (1.0 - creep.poles(dt))))


# -- the reference kernels of a modified PI model with creep (docs/delay-and-creep.md) ------------
# The models run the fused kernels of pihyst.model._kernels (delay line, predictor and creep in one
# pass). These are the kernels of the path before them (the delay line or predictor as NumPy
# passes around a creep kernel): the fused kernels are tested to equal them bit for bit.


@njit(cache=True, fastmath=False)
def forward_creep(x, r, w, s, d, ws, x_off, z_off, a, wc, cs, out):
    """Modified PI with creep: ``z = S[w^T H_r[u] + w_c^T c] + z_off``, ``u = x - x_off``."""
    for k in range(x.shape[0]):
        u = x[k] - x_off
        y = _play_sum_step(u, r, w, s)
        y = y + creep_update(u, a, wc, cs)
        out[k] = _saturation(y, d, ws) + z_off


@njit(cache=True, fastmath=False)
def inverse_creep(z, r, w, s, d, ws, z_off, x_off, a, wc, cs, out):
    """Exact per-sample inverse of :func:`forward_creep`.

    ``r, w, s`` are the eq. 13 inverse of the play part whose first weight carries the creep's
    per-sample gain ``g``: ``u(k) = PI'^{-1}[S^{-1}[z(k) - z_off] - sum_j w_cj a_j c_j(k-1)]``,
    then the creep states advance with ``u(k)``.
    """
    for k in range(z.shape[0]):
        y = _saturation(z[k] - z_off, d, ws)
        u = _play_sum_step(y - creep_memory(a, wc, cs), r, w, s)
        creep_advance(u, a, cs)
        out[k] = u + x_off


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the reference creep kernels once."""
    x = np.zeros(2)
    one = np.ones(1)
    zero = np.zeros(1)
    out = np.empty(2)
    forward_creep(x, zero, one, zero.copy(), zero, one, 0.0, 0.0, one * 0.5, one, zero.copy(), out)
    inverse_creep(x, zero, one, zero.copy(), zero, one, 0.0, 0.0, one * 0.5, one, zero.copy(), out)
