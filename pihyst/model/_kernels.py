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
    """Fused modified PI, eq. 9: ``z = w_s^T S_d[w_h^T H_r[x - x_off]] + z_off``.

    The saturation is :func:`_saturation` written out in the loop (its call per sample cost a
    third of the sample), with the same arithmetic in the same order.
    """
    m = d.shape[0]
    for k in range(x.shape[0]):
        y = _play_sum_step(x[k] - x_off, r, w, s)
        zk = ws[0] * y
        for j in range(1, m):
            v = y - d[j]
            if v > 0.0:
                zk += ws[j] * v
        out[k] = zk + z_off


@njit(cache=True, fastmath=False)
def inverse(z, r, w, s, d, ws, z_off, x_off, out):
    """Inverse modified PI, eq. 12: ``x = w_h'^T H_r'[w_s'^T S_d'[z - z_off], y0'] + x_off``
    (the saturation written out in the loop, as in :func:`forward`)."""
    m = d.shape[0]
    for k in range(z.shape[0]):
        e = z[k] - z_off
        y = ws[0] * e
        for j in range(1, m):
            v = e - d[j]
            if v > 0.0:
                y += ws[j] * v
        out[k] = _play_sum_step(y, r, w, s) + x_off


@njit(cache=True, fastmath=False)
def forward_step(xk, r, w, s, d, ws, x_off, z_off):
    """One sample of :func:`forward`; ``s`` is updated in place."""
    return _saturation(_play_sum_step(xk - x_off, r, w, s), d, ws) + z_off


@njit(cache=True, fastmath=False)
def inverse_step(zk, r, w, s, d, ws, z_off, x_off):
    """One sample of :func:`inverse`; ``s`` is updated in place."""
    return _play_sum_step(_saturation(zk - z_off, d, ws), r, w, s) + x_off


# -- creep operators inside the sample (docs/delay-and-creep.md) --------------------------------
# c_j(k) = a_j c_j(k-1) + (1 - a_j) u(k), a_j = exp(-T / tau_j), weighted into the play output.


@njit(cache=True, fastmath=False)
def creep_update(u, a, wc, cs):
    """``c_j <- a_j c_j + (1 - a_j) u`` for every operator; returns ``sum_j w_cj c_j``."""
    acc = 0.0
    for j in range(a.shape[0]):
        c = a[j] * cs[j] + (1.0 - a[j]) * u
        cs[j] = c
        acc += wc[j] * c
    return acc


@njit(cache=True, fastmath=False)
def creep_memory(a, wc, cs):
    """``sum_j w_cj a_j c_j(k-1)``: the creep output of the next sample before its input is known."""
    acc = 0.0
    for j in range(a.shape[0]):
        acc += wc[j] * (a[j] * cs[j])
    return acc


@njit(cache=True, fastmath=False)
def creep_advance(u, a, cs):
    """``c_j <- a_j c_j + (1 - a_j) u`` (the inverse's update, once the input ``u`` is solved)."""
    for j in range(a.shape[0]):
        cs[j] = a[j] * cs[j] + (1.0 - a[j]) * u


# -- the loop delay inside the sample (docs/delay-and-creep.md, pihyst.model.delayed) -------------
# The delay line's x(k - delay) = (1 - f) x(k - L) + f x(k - L - 1) (x(k - L) when f = 0) reads
# x[j] from the signal itself for j = k - L >= 0 and from the history (the h = history_length
# inputs before the signal, oldest first, in the run state: hist[h + j]) before that. The causal
# predictor (pihyst.model.predict_ahead) keeps its two previous samples in scalars:
# zh = z + q d1 + c2 (d1 - d0), d1 = z(k) - z(k-1), d0 = z(k-1) - z(k-2), c2 = q (q + 1) / 2.
# Both store their history back in the state's layout at the end of the call, so a streaming run
# (chunks, steppers) is unchanged.


@njit(cache=True, fastmath=False)
def delay_start(x, hist):
    """Before the first sample (history NaN) the input has held its first value."""
    if hist.shape[0] > 0 and x.shape[0] > 0 and hist[0] != hist[0]:
        for i in range(hist.shape[0]):
            hist[i] = x[0]


@njit(cache=True, fastmath=False)
def delay_keep(x, hist):
    """The history after ``x``: its last ``h`` inputs, oldest first (after :func:`delay_start`)."""
    h = hist.shape[0]
    n = x.shape[0]
    if n >= h:
        for i in range(h):
            hist[i] = x[n - h + i]
        return
    for i in range(h - n):
        hist[i] = hist[i + n]
    for i in range(n):
        hist[h - n + i] = x[i]


@njit(cache=True, fastmath=False)
def predictor_start(z, ph):
    """The predictor's ``(z(k-2), z(k-1))`` before ``z[0]``: the state's, or ``z[0]`` twice at rest."""
    if ph.shape[0] == 0 or z.shape[0] == 0 or ph[0] != ph[0]:
        return (z[0], z[0]) if z.shape[0] > 0 else (0.0, 0.0)
    return (ph[0], ph[1])


# The fused kernels write the delay line, the creep update and the saturation out inside their
# loop: a numba call per sample (or numba's own inlining, which counts references to the arrays it
# passes) costs more than the arithmetic of the sample. The arithmetic is that of the helpers above,
# in their order, so the outputs equal the reference path's bit for bit (tests/test_fused.py).


@njit(cache=True, fastmath=False)
def forward_fused(x, r, w, s, d, ws, x_off, z_off, a, wc, cs, hist, lag, frac, la, ls, out):
    """Modified PI with a loop delay, creep and an output lag in one pass (eq. 9,
    docs/delay-and-creep.md, docs/output-lag.md).

    ``y(k) = S[w^T H_r[u(k)] + w_c^T c(k)] + z_off`` with ``u(k) = x(k - delay) - x_off``:
    the delay line above (history ``hist``, ``lag`` and ``frac`` of
    :func:`pihyst.model.split_delay`; empty for no delay), the creep states ``cs`` (empty for no
    creep) updated inside the sample, as the exported C header does; then the output lag
    ``z(k) = la z(k-1) + (1 - la) y(k)`` (docs eq. L1; ``ls`` holds ``z(k-1)``, NaN before the
    first sample, empty for no lag). ``x`` and ``out`` must not overlap when there is a delay.
    """
    delay_start(x, hist)
    h = hist.shape[0]
    nc = a.shape[0]
    m = d.shape[0]
    g = 1.0 - frac
    nl = ls.shape[0]
    pl = ls[0] if nl > 0 else 0.0
    for k in range(x.shape[0]):
        j = k - lag  # the delay line
        xd = x[j] if j >= 0 else hist[h + j]
        if frac != 0.0:
            j -= 1
            xb = x[j] if j >= 0 else hist[h + j]
            xd = g * xd + frac * xb
        u = xd - x_off
        y = _play_sum_step(u, r, w, s)
        if nc > 0:  # creep_update
            acc = 0.0
            for i in range(nc):
                c = a[i] * cs[i] + (1.0 - a[i]) * u
                cs[i] = c
                acc += wc[i] * c
            y = y + acc
        z = ws[0] * y  # _saturation
        for i in range(1, m):
            v = y - d[i]
            if v > 0.0:
                z += ws[i] * v
        z = z + z_off
        if nl > 0:  # the output lag, docs eq. L1
            pl = z if pl != pl else la * pl + (1.0 - la) * z  # at rest before: z(0) = y(0)
            z = pl
        out[k] = z
    delay_keep(x, hist)
    if nl > 0:
        ls[0] = pl


@njit(cache=True, fastmath=False)
def inverse_fused(z, r, w, s, d, ws, z_off, x_off, a, wc, cs, ph, q, advance, la, ls, out):
    """Inverse modified PI with the output lag's inverse, the delay's causal predictor and exact
    creep solve in one pass.

    With an output lag (``ls`` holds the previous desired sample, NaN before the first; empty for
    none) the desired ``z(k)`` is first taken back through the lag, ``y(k) = (z(k) - la z(k-1)) /
    (1 - la)`` (docs eq. L2, exact and causal). ``zh(k)`` is that advanced by the causal predictor
    above (``q = delay / T``; ``advance=False`` or an empty predictor history ``ph`` leave it), then
    eq. 12 with the creep of :func:`pihyst.model.InverseModifiedPI`: ``u = PI'^{-1}[S^{-1}[zh -
    z_off] - sum_j w_cj a_j c_j(k-1)]``, the creep states advance with ``u``, ``x = u + x_off``.
    ``ph`` keeps the two previous (unadvanced) samples, oldest first.
    """
    pred = ph.shape[0] > 0
    nl = ls.shape[0]
    pl = ls[0] if nl > 0 else 0.0
    p2, p1 = predictor_start(z, ph)
    c2 = q * (q + 1.0) / 2.0
    nc = a.shape[0]
    m = d.shape[0]
    for k in range(z.shape[0]):
        zk = z[k]
        if nl > 0:  # the output lag's inverse, docs eq. L2
            yk = zk if pl != pl else (zk - la * pl) / (1.0 - la)  # at rest before: y(0) = z(0)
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
        y = ws[0] * e  # _saturation
        for i in range(1, m):
            v = e - d[i]
            if v > 0.0:
                y += ws[i] * v
        if nc > 0:
            mem = 0.0  # creep_memory
            for i in range(nc):
                mem += wc[i] * (a[i] * cs[i])
            u = _play_sum_step(y - mem, r, w, s)
            for i in range(nc):  # creep_advance
                cs[i] = a[i] * cs[i] + (1.0 - a[i]) * u
        else:
            u = _play_sum_step(y, r, w, s)
        out[k] = u + x_off
    if pred and z.shape[0] > 0:
        ph[0] = p2
        ph[1] = p1
    if nl > 0:
        ls[0] = pl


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
    # The models' parameter arrays are read-only (a separate compiled signature): warm those.
    ro = np.zeros(1)
    one = np.ones(1)
    half = np.full(1, 0.5)
    for a in (ro, one, half):
        a.setflags(write=False)
    nan = np.full(1, np.nan)
    forward_fused(x, ro, one, s, ro, one, 0.0, 0.0, half, one, s.copy(), np.full(2, np.nan), 1, 0.5, 0.5,
                  nan.copy(), out)
    inverse_fused(x, ro, one, s, ro, one, 0.0, 0.0, half, one, s.copy(), np.full(2, np.nan), 1.0, True,
                  0.5, nan.copy(), out)
