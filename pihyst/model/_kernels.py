"""Compiled kernels (numba) and the plain reference loops they are tested against.

All kernels work on float64 arrays and update the play state ``s`` in place; the
public, value-returning API in :mod:`pihyst.model` copies the state first. Index 0 of
a saturation is the identity term (``d_0 = 0``, eq. 7), the others are one-sided
dead-zones ``max(y - d_j, 0)``.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit  # numba's, with a record of what is compiled


@njit(cache=True, fastmath=False)
def play_clamp(xk, r, p):
    """One play operator's new state (eq. 1): ``max(x - r, min(x + r, p))``."""
    hi = xk + r
    if p > hi:
        p = hi
    lo = xk - r
    if p < lo:
        p = lo
    return p


@njit(cache=True, fastmath=False)
def play_bank(x, r, s, out):
    """Play outputs of every operator (eq. 1-2) for every sample: ``out[k, i]``."""
    n = r.shape[0]
    for k in range(x.shape[0]):
        xk = x[k]
        for i in range(n):
            v = play_clamp(xk, r[i], s[i])
            s[i] = v
            out[k, i] = v


@njit(cache=True, fastmath=False)
def deadzone_bank(y, d, out):
    """Dead-zone outputs ``S_dj[y]`` (eq. 7) for every sample: ``out[k, j]``."""
    m = d.shape[0]
    for k in range(y.shape[0]):
        yk = y[k]
        out[k, 0] = yk
        for j in range(1, m):
            v = yk - d[j]
            out[k, j] = v if v > 0.0 else 0.0


@njit(cache=True, fastmath=False)
def _play_sum_step(xk, r, w, s):
    acc = 0.0
    for i in range(r.shape[0]):
        v = play_clamp(xk, r[i], s[i])
        s[i] = v
        acc += w[i] * v
    return acc


@njit(cache=True, fastmath=False)
def _saturation(y, d, ws):
    acc = ws[0] * y
    for j in range(1, d.shape[0]):
        v = y - d[j]
        if v > 0.0:
            acc += ws[j] * v
    return acc


@njit(cache=True, fastmath=False)
def forward(x, r, w, s, d, ws, x_off, z_off, out):
    """Fused modified PI, eq. 9: ``z = w_s^T S_d[w_h^T H_r[x - x_off]] + z_off``."""
    for k in range(x.shape[0]):
        y = _play_sum_step(x[k] - x_off, r, w, s)
        out[k] = _saturation(y, d, ws) + z_off


@njit(cache=True, fastmath=False)
def inverse(z, r, w, s, d, ws, z_off, x_off, out):
    """Inverse modified PI, eq. 12: ``x = w_h'^T H_r'[w_s'^T S_d'[z - z_off], y0'] + x_off``."""
    for k in range(z.shape[0]):
        y = _saturation(z[k] - z_off, d, ws)
        out[k] = _play_sum_step(y, r, w, s) + x_off


@njit(cache=True, fastmath=False)
def forward_step(xk, r, w, s, d, ws, x_off, z_off):
    """One sample of :func:`forward`; ``s`` is updated in place."""
    return _saturation(_play_sum_step(xk - x_off, r, w, s), d, ws) + z_off


@njit(cache=True, fastmath=False)
def inverse_step(zk, r, w, s, d, ws, z_off, x_off):
    """One sample of :func:`inverse`; ``s`` is updated in place."""
    return _play_sum_step(_saturation(zk - z_off, d, ws), r, w, s) + x_off


def forward_reference(x, r, w, s, d, ws, x_off=0.0, z_off=0.0):
    """Plain per-sample numpy loop of eq. 9, the reference for tests and benchmarks.

    Returns ``(z, s)`` without touching the arguments.
    """
    s = np.array(s, dtype=float)
    r = np.asarray(r, dtype=float)
    w = np.asarray(w, dtype=float)
    d = np.asarray(d, dtype=float)
    ws = np.asarray(ws, dtype=float)
    out = np.empty(len(x))
    for k, xk in enumerate(np.asarray(x, dtype=float)):
        xk = xk - x_off
        s = np.maximum(xk - r, np.minimum(xk + r, s))
        y = float(w @ s)
        dz = np.maximum(y - d, 0.0)
        dz[0] = y
        out[k] = float(ws @ dz) + z_off
    return out, s


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel once."""
    x = np.zeros(2)
    r = np.zeros(1)
    w = np.ones(1)
    s = np.zeros(1)
    out = np.empty(2)
    forward(x, r, w, s, r, w, 0.0, 0.0, out)
    inverse(x, r, w, s, r, w, 0.0, 0.0, out)
    forward_step(0.0, r, w, s, r, w, 0.0, 0.0)
    inverse_step(0.0, r, w, s, r, w, 0.0, 0.0)
    play_bank(x, r, s, np.empty((2, 1)))
    deadzone_bank(x, r, np.empty((2, 1)))
