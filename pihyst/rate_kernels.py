"""Compiled kernels of the rate-dependent modified PI model (eq. 16-21) and their reference loops.

The state of a forward run is one float64 array ``st`` of ``n + 1`` values: the ``n`` play
states, then the previous input sample (``NaN`` before the first sample, so that
``v(0) = 0``, eq. 16). The inverse keeps the same play states (those of the *forward* model
it inverts) and, last, the previous desired output (for the desired-trajectory rate).
Kernels update ``st`` in place; :mod:`pihyst.rate` copies it first.

The rate is clipped to ``[0, v_max]``: beyond the identified range the straight lines of
eq. 17 are an extrapolation that can turn slopes negative, and forward and inverse must use
the same rule for the inverse to be exact.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _saturation


@njit(cache=True, fastmath=False)
def _rate(xk, prev, dt, v_max):
    """``v = |x(k) - x(k-1)| / T`` (eq. 16 with magnitude), 0 when there is no previous sample."""
    if prev != prev:
        return 0.0
    v = abs(xk - prev) / dt
    return v if v < v_max else v_max


@njit(cache=True, fastmath=False)
def _clip_rate(v, v_max):
    if v < 0.0:
        return 0.0
    return v if v < v_max else v_max


@njit(cache=True, fastmath=False)
def _rate_play_sum(xk, v, r, w, dc, s):
    """``w_h(v)^T H_r[x]`` with ``w_h(v) = w_hat + v dc`` (eq. 17-18, ``dc`` = differenced c)."""
    acc = 0.0
    acc_c = 0.0
    for i in range(r.shape[0]):
        lo = xk - r[i]
        hi = xk + r[i]
        p = s[i]
        if p > hi:
            p = hi
        if p < lo:
            p = lo
        s[i] = p
        acc += w[i] * p
        acc_c += dc[i] * p
    # With c = 0 this adds an exact zero, so the rate-independent model is reproduced bit for bit.
    return acc + v * acc_c


@njit(cache=True, fastmath=False)
def rate_forward(x, r, w, dc, v_max, dt, st, d, ws, x_off, z_off, out):
    """Rate-dependent modified PI, eq. 19: ``z = w_s^T S_d[w_h(v)^T H_r[x - x_off]] + z_off``."""
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    for k in range(x.shape[0]):
        xk = x[k]
        v = _rate(xk, prev, dt, v_max)
        out[k] = _saturation(_rate_play_sum(xk - x_off, v, r, w, dc, s), d, ws) + z_off
        prev = xk
    st[n] = prev


@njit(cache=True, fastmath=False)
def rate_forward_step(xk, r, w, dc, v_max, dt, st, d, ws, x_off, z_off):
    """One sample of :func:`rate_forward`; ``st`` is updated in place."""
    n = r.shape[0]
    v = _rate(xk, st[n], dt, v_max)
    st[n] = xk
    return _saturation(_rate_play_sum(xk - x_off, v, r, w, dc, st[:n]), d, ws) + z_off


@njit(cache=True, fastmath=False, error_model="numpy")
def _inverse_sample(zk, v, r, Wh, c, s, dsp, wsp, z_off, x_off, work):
    """Eq. 20-21 for one sample at rate ``v``; ``s`` holds the forward play states.

    The inverse parameters are recomputed from ``w_h(v)``: slopes ``W(v) = W_hat + c v``,
    weights by differencing, ``r'_i = sum_{j<=i} w_j (r_i - r_j)``,
    ``w'_0 = 1/w_0``, ``w'_i = -w_i / (W_i W_{i-1})``. The inverse play states are the
    ``y'_0`` formula of eq. 21 applied to the current forward play states, so when ``r'``
    changes they stay the states the forward model would have; after the inverse output is
    known the forward play states advance with it. Zero slopes (only in forced inverses)
    give inf or NaN instead of an exception.
    """
    n = r.shape[0]
    W = work[0]
    wv = work[1]
    u = _saturation(zk - z_off, dsp, wsp)
    W_prev = 0.0
    for i in range(n):
        Wi = Wh[i] + c[i] * v
        W[i] = Wi
        wv[i] = Wi - W_prev
        W_prev = Wi
    sp = work[2]
    tail = 0.0
    for i in range(n - 1, -1, -1):
        sp[i] = W[i] * s[i] + tail
        tail += wv[i] * s[i]
    acc = 0.0
    wr = 0.0
    for i in range(n):
        wr += wv[i] * r[i]
        rp = W[i] * r[i] - wr
        wp = 1.0 / wv[0] if i == 0 else -wv[i] / (W[i] * W[i - 1])
        p = sp[i]
        if p > u + rp:
            p = u + rp
        if p < u - rp:
            p = u - rp
        acc += wp * p
    for i in range(n):
        lo = acc - r[i]
        hi = acc + r[i]
        p = s[i]
        if p > hi:
            p = hi
        if p < lo:
            p = lo
        s[i] = p
    return acc + x_off


@njit(cache=True, fastmath=False)
def rate_inverse(z, rate, use_desired, r, Wh, c, v_max, dt, st, dsp, wsp, z_off, x_off, out):
    """Inverse rate-dependent modified PI (eq. 20-21) over a signal.

    ``use_desired``: the rate of sample k is ``|z(k) - z(k-1)| / T`` of the desired output
    itself; otherwise ``rate[k]`` (clipped to ``[0, v_max]``).
    """
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    work = np.empty((3, n))
    for k in range(z.shape[0]):
        zk = z[k]
        v = _rate(zk, prev, dt, v_max) if use_desired else _clip_rate(rate[k], v_max)
        out[k] = _inverse_sample(zk, v, r, Wh, c, s, dsp, wsp, z_off, x_off, work)
        prev = zk
    st[n] = prev


@njit(cache=True, fastmath=False)
def rate_inverse_step(zk, vk, r, Wh, c, v_max, dt, st, dsp, wsp, z_off, x_off, work):
    """One sample of :func:`rate_inverse`; a NaN ``vk`` means "use the desired output's rate"."""
    n = r.shape[0]
    v = _rate(zk, st[n], dt, v_max) if vk != vk else _clip_rate(vk, v_max)
    st[n] = zk
    return _inverse_sample(zk, v, r, Wh, c, st[:n], dsp, wsp, z_off, x_off, work)


# -- plain reference loops (tests and benchmarks) --------------------------------------------
def _reference_rates(x, prev, dt, v_max):
    x = np.asarray(x, dtype=float)
    before = np.concatenate([[prev], x[:-1]])
    v = np.abs(x - before) / dt
    v[np.isnan(before)] = 0.0
    return np.minimum(v, v_max)


def _reference_saturation(y, d, ws):
    dz = np.maximum(y - d, 0.0)
    dz[0] = y
    return float(ws @ dz)


def rate_forward_reference(x, r, w_hat, c, v_max, dt, st, d, ws, x_off=0.0, z_off=0.0):
    """Plain per-sample numpy loop of eq. 16-19; returns ``(z, st)``, arguments untouched."""
    r, w_hat, c, d, ws = (np.asarray(a, dtype=float) for a in (r, w_hat, c, d, ws))
    st = np.array(st, dtype=float)
    n = r.size
    s = st[:n]
    W_hat = np.cumsum(w_hat)
    v_all = _reference_rates(x, st[n], dt, v_max)
    out = np.empty(len(x))
    for k, xk in enumerate(np.asarray(x, dtype=float)):
        w_v = np.diff(W_hat + c * v_all[k], prepend=0.0)
        s = np.maximum(xk - x_off - r, np.minimum(xk - x_off + r, s))
        out[k] = _reference_saturation(float(w_v @ s), d, ws) + z_off
    if len(x):
        st[n] = float(x[-1])
    st[:n] = s
    return out, st


def rate_inverse_reference(z, rate, r, w_hat, c, v_max, dt, st, dsp, wsp, z_off=0.0, x_off=0.0):
    """Plain loop of eq. 20-21 (``rate=None``: the desired output's rate); returns ``(x, st)``."""
    r, w_hat, c, dsp, wsp = (np.asarray(a, dtype=float) for a in (r, w_hat, c, dsp, wsp))
    st = np.array(st, dtype=float)
    z = np.asarray(z, dtype=float)
    n = r.size
    s = st[:n]
    if rate is None:
        v_all = _reference_rates(z, st[n], dt, v_max)
    else:
        v_all = np.clip(np.asarray(rate, dtype=float), 0.0, v_max)
    W_hat = np.cumsum(w_hat)
    out = np.empty(z.size)
    for k, zk in enumerate(z):
        W = W_hat + c * v_all[k]
        w = np.diff(W, prepend=0.0)
        rp = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(n)])
        wp = np.concatenate([[1.0 / w[0]], -w[1:] / (W[1:] * W[:-1])])
        sp = np.array([W[i] * s[i] + np.sum(w[i + 1 :] * s[i + 1 :]) for i in range(n)])
        u = _reference_saturation(zk - z_off, dsp, wsp)
        sp = np.maximum(u - rp, np.minimum(u + rp, sp))
        xk = float(wp @ sp)
        s = np.maximum(xk - r, np.minimum(xk + r, s))
        out[k] = xk + x_off
    if z.size:
        st[n] = float(z[-1])
    st[:n] = s
    return out, st


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel once."""
    x = np.zeros(2)
    one = np.ones(1)
    zero = np.zeros(1)
    st = np.array([0.0, np.nan])
    out = np.empty(2)
    rate_forward(x, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one, 0.0, 0.0, out)
    rate_forward_step(0.0, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one, 0.0, 0.0)
    for use in (True, False):
        rate_inverse(x, x, use, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one, 0.0, 0.0, out)
    rate_inverse_step(0.0, np.nan, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one, 0.0, 0.0,
                      np.empty((3, 1)))
