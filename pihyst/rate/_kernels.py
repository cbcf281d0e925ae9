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

from .._jit import njit  # numba's, with a record of what is compiled
from ..model._kernels import (
    _saturation,
    creep_advance,
    creep_memory,
    creep_update,
    delay_keep,
    delay_start,
    play_clamp,
    predictor_start,
)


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
        p = play_clamp(xk, r[i], s[i])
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


MODE_RATE = 0
MODE_DESIRED = 1


@njit(cache=True, fastmath=False, error_model="numpy")
def _inverse_x(u, v, r, Wh, c, s, work):
    """Eq. 20-21 for one sample at rate ``v``: the input (offset removed) that gives ``u``.

    ``u`` is the saturation inverse of the desired output; ``s`` holds the forward play states
    (not modified). The inverse parameters are recomputed from ``w_h(v)``: slopes
    ``W(v) = W_hat + c v``, weights by differencing, ``r'_i = sum_{j<=i} w_j (r_i - r_j)``,
    ``w'_0 = 1/w_0``, ``w'_i = -w_i / (W_i W_{i-1})``. The inverse play states are the
    ``y'_0`` formula of eq. 21 applied to the current forward play states, so when ``r'``
    changes they stay the states the forward model would have. Zero slopes (only in forced
    inverses) give inf or NaN instead of an exception.
    """
    n = r.shape[0]
    W = work[0]
    wv = work[1]
    sp = work[2]
    W_prev = 0.0
    for i in range(n):
        Wi = Wh[i] + c[i] * v
        W[i] = Wi
        wv[i] = Wi - W_prev
        W_prev = Wi
    tail = 0.0
    for i in range(n - 1, -1, -1):
        sp[i] = W[i] * s[i] + tail
        tail += wv[i] * s[i]
    acc = u / wv[0]  # r'_0 = 0: the first inverse play is the identity
    wr = wv[0] * r[0]
    for i in range(1, n):
        wr += wv[i] * r[i]
        rp = W[i] * r[i] - wr
        p = sp[i]
        if p > u + rp:
            p = u + rp
        if p < u - rp:
            p = u - rp
        acc -= wv[i] / (W[i] * W[i - 1]) * p
    return acc


@njit(cache=True, fastmath=False)
def _advance(s, r, x):
    """The forward play states after input ``x`` (eq. 1-2)."""
    for i in range(r.shape[0]):
        s[i] = play_clamp(x, r[i], s[i])


@njit(cache=True, fastmath=False)
def _inverse_sample(zk, z_prev, vk, mode, r, Wh, c, v_max, dt, s, dsp, wsp, z_off, x_off, work):
    u = _saturation(zk - z_off, dsp, wsp)
    v = _clip_rate(vk, v_max) if mode == MODE_RATE else _rate(zk, z_prev, dt, v_max)
    x = _inverse_x(u, v, r, Wh, c, s, work)
    _advance(s, r, x)
    return x + x_off


@njit(cache=True, fastmath=False)
def rate_inverse(z, rate, mode, r, Wh, c, v_max, dt, st, dsp, wsp, z_off, x_off, out):
    """Inverse rate-dependent modified PI (eq. 20-21) over a signal.

    The rate of sample k: ``mode`` 0 (``MODE_RATE``), ``rate[k]`` (clipped to ``[0, v_max]``);
    1 (``MODE_DESIRED``), the desired output's own rate ``|z(k) - z(k-1)| / T``, with ``v = 0``
    for the first sample of a run from rest.
    """
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    work = np.empty((3, n))
    for k in range(z.shape[0]):
        zk = z[k]
        out[k] = _inverse_sample(zk, prev, rate[k], mode, r, Wh, c, v_max, dt, s, dsp, wsp,
                                 z_off, x_off, work)
        prev = zk
    st[n] = prev


@njit(cache=True, fastmath=False)
def rate_inverse_step(zk, vk, mode, r, Wh, c, v_max, dt, st, dsp, wsp, z_off, x_off, work):
    """One sample of :func:`rate_inverse` (``vk`` is used in mode 0 only)."""
    n = r.shape[0]
    prev = st[n]
    st[n] = zk
    return _inverse_sample(zk, prev, vk, mode, r, Wh, c, v_max, dt, st[:n], dsp, wsp, z_off,
                           x_off, work)


# -- with a loop delay and creep operators (docs/delay-and-creep.md), in one pass -------------------
# As in pihyst.model._kernels, the fused kernels write the delay line, predictor, creep and
# saturation out inside their loop (a call per sample costs more than its arithmetic), in the
# order of the helpers, so they equal the reference path bit for bit (tests/test_fused.py).
@njit(cache=True, fastmath=False)
def rate_forward_fused(x, r, w, dc, v_max, dt, st, d, ws, x_off, z_off, a, wc, cs, hist, lag, frac, la, ls,
                       out):
    """:func:`rate_forward` on the delayed input, with creep and an output lag, in one pass (eq. 16-19).

    ``xd(k) = x(k - delay)`` by the delay line of :func:`pihyst.model._kernels.forward_fused`
    (history ``hist``, empty for no delay); the rate is the delayed input's, ``v = |xd(k) -
    xd(k-1)| / T``; ``y = S[w_h(v)^T H_r[u] + w_c^T c] + z_off`` with ``u = xd - x_off`` and the
    creep states ``cs`` (empty for no creep) updated inside the sample; then the output lag of
    docs eq. L1 (pole ``la``, previous output ``ls``; empty for none). ``x`` and ``out`` must
    not overlap when there is a delay.
    """
    nl = ls.shape[0]
    pl = ls[0] if nl > 0 else 0.0
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    h = hist.shape[0]
    nc = a.shape[0]
    m = d.shape[0]
    g = 1.0 - frac
    delay_start(x, hist)
    for k in range(x.shape[0]):
        j = k - lag  # the delay line
        xk = x[j] if j >= 0 else hist[h + j]
        if frac != 0.0:
            j -= 1
            xb = x[j] if j >= 0 else hist[h + j]
            xk = g * xk + frac * xb
        v = _rate(xk, prev, dt, v_max)
        u = xk - x_off
        y = _rate_play_sum(u, v, r, w, dc, s)
        if nc > 0:  # creep_update
            acc = 0.0
            for i in range(nc):
                c = a[i] * cs[i] + (1.0 - a[i]) * u
                cs[i] = c
                acc += wc[i] * c
            y = y + acc
        zk = ws[0] * y  # _saturation
        for i in range(1, m):
            e = y - d[i]
            if e > 0.0:
                zk += ws[i] * e
        zk = zk + z_off
        if nl > 0:  # the output lag, docs eq. L1 (at rest before: z(0) = y(0))
            pl = zk if pl != pl else la * pl + (1.0 - la) * zk
            zk = pl
        out[k] = zk
        prev = xk
    st[n] = prev
    delay_keep(x, hist)
    if nl > 0:
        ls[0] = pl


@njit(cache=True, fastmath=False)
def rate_inverse_fused(z, rate, mode, r, Wh, c, v_max, dt, st, dsp, wsp, z_off, x_off, a, wc, cs, ph, q,
                       advance, la, ls, out):
    """:func:`rate_inverse` on the advanced desired output, with the exact creep solve, in one pass.

    With an output lag (pole ``la``, previous desired sample ``ls``; empty for none) ``z(k)`` is
    first taken back through it, docs eq. L2. ``zh(k)`` is that ``z(k)`` advanced by the causal
    predictor (``q = delay / T``; ``advance=False`` or
    an empty predictor history ``ph`` leave it); the desired rate (``mode`` 1) is ``zh``'s. With
    creep, ``Wh`` is ``W_hat + g`` (the creep's per-sample gain on every reference slope) and eq. 21
    inverts ``PI'(v)`` at ``S^{-1}[zh - z_off] - sum_j w_cj a_j c_j(k-1)``; the forward play states
    and the creep states then advance with the solved input.
    """
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    work = np.empty((3, n))
    nc = a.shape[0]
    m = dsp.shape[0]
    pred = ph.shape[0] > 0
    p2, p1 = predictor_start(z, ph)
    c2 = q * (q + 1.0) / 2.0
    nl = ls.shape[0]
    pl = ls[0] if nl > 0 else 0.0
    for k in range(z.shape[0]):
        zk = z[k]
        if nl > 0:  # the output lag's inverse, docs eq. L2 (at rest before: y(0) = z(0))
            yk = zk if pl != pl else (zk - la * pl) / (1.0 - la)
            pl = zk
            zk = yk
        zh = zk
        if pred:
            if advance:  # the causal predictor
                d1 = zk - p1
                zh = zk + q * d1 + c2 * (d1 - (p1 - p2))
            p2 = p1
            p1 = zk
        e = zh - z_off
        u = wsp[0] * e  # _saturation
        for i in range(1, m):
            t = e - dsp[i]
            if t > 0.0:
                u += wsp[i] * t
        if nc > 0:
            mem = 0.0  # creep_memory
            for i in range(nc):
                mem += wc[i] * (a[i] * cs[i])
            u = u - mem
        v = _clip_rate(rate[k], v_max) if mode == MODE_RATE else _rate(zh, prev, dt, v_max)
        xk = _inverse_x(u, v, r, Wh, c, s, work)
        _advance(s, r, xk)
        for i in range(nc):  # creep_advance
            cs[i] = a[i] * cs[i] + (1.0 - a[i]) * xk
        out[k] = xk + x_off
        prev = zh
    st[n] = prev
    if pred and z.shape[0] > 0:
        ph[0] = p2
        ph[1] = p1
    if nl > 0:
        ls[0] = pl


# -- the reference kernels with creep of the path before the fused ones (tests/test_fused.py) ------
# The delay line or predictor ran as NumPy passes around these; the fused kernels equal them.
@njit(cache=True, fastmath=False)
def rate_forward_creep(x, r, w, dc, v_max, dt, st, d, ws, x_off, z_off, a, wc, cs, out):
    """:func:`rate_forward` with creep: ``z = S[w_h(v)^T H_r[u] + w_c^T c] + z_off``, ``u = x - x_off``."""
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    for k in range(x.shape[0]):
        xk = x[k]
        v = _rate(xk, prev, dt, v_max)
        u = xk - x_off
        y = _rate_play_sum(u, v, r, w, dc, s)
        y = y + creep_update(u, a, wc, cs)
        out[k] = _saturation(y, d, ws) + z_off
        prev = xk
    st[n] = prev


@njit(cache=True, fastmath=False)
def rate_inverse_creep(z, rate, mode, r, Wg, c, v_max, dt, st, dsp, wsp, z_off, x_off, a, wc, cs, out):
    """Exact per-sample inverse of :func:`rate_forward_creep` (eq. 20-21 on ``PI'``).

    ``Wg = W_hat + g``: the creep's per-sample gain ``g`` added to every reference slope, so
    eq. 21 inverts ``PI'(v)`` applied to ``S^{-1}[z] - sum_j w_cj a_j c_j(k-1)``; the forward
    play states and the creep states then advance with the solved input.
    """
    n = r.shape[0]
    s = st[:n]
    prev = st[n]
    work = np.empty((3, n))
    for k in range(z.shape[0]):
        zk = z[k]
        u = _saturation(zk - z_off, dsp, wsp) - creep_memory(a, wc, cs)
        v = _clip_rate(rate[k], v_max) if mode == MODE_RATE else _rate(zk, prev, dt, v_max)
        xk = _inverse_x(u, v, r, Wg, c, s, work)
        _advance(s, r, xk)
        creep_advance(xk, a, cs)
        out[k] = xk + x_off
        prev = zk
    st[n] = prev


# -- plain reference loops (tests and benchmarks) --------------------------------------------
def reference_rates(x, prev, dt, v_max):
    """The rates ``v(k) = |x(k) - x(k-1)| / T`` of a whole signal (eq. 16 with magnitude), clipped to
    ``v_max``; ``prev`` is the sample before ``x[0]`` (NaN for none: ``v(0) = 0``)."""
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
    v_all = reference_rates(x, st[n], dt, v_max)
    out = np.empty(len(x))
    for k, xk in enumerate(np.asarray(x, dtype=float)):
        w_v = np.diff(W_hat + c * v_all[k], prepend=0.0)
        s = np.maximum(xk - x_off - r, np.minimum(xk - x_off + r, s))
        out[k] = _reference_saturation(float(w_v @ s), d, ws) + z_off
    if len(x):
        st[n] = float(x[-1])
    st[:n] = s
    return out, st


def _reference_inverse_x(u, W, r, s):
    w = np.diff(W, prepend=0.0)
    n = r.size
    rp = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(n)])
    wp = np.concatenate([[1.0 / w[0]], -w[1:] / (W[1:] * W[:-1])])
    sp = np.array([W[i] * s[i] + np.sum(w[i + 1 :] * s[i + 1 :]) for i in range(n)])
    return float(wp @ np.maximum(u - rp, np.minimum(u + rp, sp)))


def rate_inverse_reference(z, rate, r, w_hat, c, v_max, dt, st, dsp, wsp, z_off=0.0, x_off=0.0):
    """Plain loop of eq. 20-21; returns ``(x, st)``, arguments untouched.

    ``rate``: an array, or ``"desired"`` for the desired output's own rate.
    """
    r, w_hat, c, dsp, wsp = (np.asarray(a, dtype=float) for a in (r, w_hat, c, dsp, wsp))
    st = np.array(st, dtype=float)
    z = np.asarray(z, dtype=float)
    n = r.size
    s = st[:n]
    if isinstance(rate, str) and rate == "desired":
        v_all = reference_rates(z, st[n], dt, v_max)
    else:
        v_all = np.clip(np.asarray(rate, dtype=float), 0.0, v_max)
    W_hat = np.cumsum(w_hat)
    out = np.empty(z.size)
    for k, zk in enumerate(z):
        u = _reference_saturation(zk - z_off, dsp, wsp)
        v = v_all[k]
        xk = _reference_inverse_x(u, W_hat + c * v, r, s)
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
    for mode in (MODE_RATE, MODE_DESIRED):
        rate_inverse(x, x, mode, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one, 0.0, 0.0,
                     out)
        rate_inverse_step(0.0, 0.0, mode, zero, one, zero, np.inf, 1e-3, st.copy(), zero, one,
                          0.0, 0.0, np.empty((3, 1)))
    # The fused kernels, with read-only parameter arrays as the models pass them.
    ro, ro1, half = np.zeros(1), np.ones(1), np.full(1, 0.5)
    for a in (ro, ro1, half):
        a.setflags(write=False)
    rate_forward_fused(x, ro, ro1, ro, np.inf, 1e-3, st.copy(), ro, ro1, 0.0, 0.0, half, ro1, zero.copy(),
                       np.full(2, np.nan), 1, 0.5, 0.5, np.full(1, np.nan), out)
    for mode in (MODE_RATE, MODE_DESIRED):
        rate_inverse_fused(x, x, mode, ro, ro1, ro, np.inf, 1e-3, st.copy(), ro, ro1, 0.0, 0.0, half, ro1,
                           zero.copy(), np.full(2, np.nan), 1.0, True, 0.5, np.full(1, np.nan), out)
