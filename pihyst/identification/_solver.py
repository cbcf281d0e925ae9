"""The least-squares stages of :func:`pihyst.fit`: regressors, eq. 10 and the refinement.

One candidate delay gives one set of regressors, computed once: the play outputs ``H`` of the
delayed input (eq. 1-2) and, with creep, the low-pass outputs ``C`` of the same input
(:func:`pihyst.model.lowpass_bank`). Both stages work on these matrices only, never on full
model runs:

- :func:`linear_stage`: eq. 10, linear in the cumulative play slopes, the creep weights and the
  inverse saturation slopes, by (bounded) linear least squares.
- :func:`refine`: the output error of eq. 9 by nonlinear least squares with an analytic
  Jacobian. With ``y = Hd W + C w_c`` (``Hd`` the play outputs differenced so the unknowns are
  the cumulative slopes ``W``) and ``z = sum_j W_sj (S_j[y] - S_{j+1}[y]) + z_off`` (``S_0 = y``,
  ``S_j = max(y - d_j, 0)``), the derivatives are closed forms: ``dz/dW = s(y) Hd``,
  ``dz/dw_c = s(y) C``, ``dz/dW_sj = S_j - S_{j+1}``, ``dz/dz_off = 1``, where ``s(y)`` is the
  saturation's slope at ``y``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._lazy import import_module, lazy_function
from ..model import _kernels as kernels
from ..model._creep import lowpass_bank
from ..model._delay import delayed
from ..model._modified import invert_saturation

least_squares = lazy_function("scipy.optimize", "least_squares")  # scipy.optimize: ~0.7 s to import
lsq_linear = lazy_function("scipy.optimize", "lsq_linear")

__all__ = ["Bank", "Refined", "bank", "linear_stage", "refine", "saturate", "single_thread_blas"]


def single_thread_blas(fn):
    """Run ``fn`` with the BLAS/LAPACK thread pool limited to one thread (threadpoolctl).

    The least-squares problems here are tall and narrow (thousands of rows, tens of columns):
    a multi-threaded BLAS spends far longer starting and synchronising threads than computing,
    and on a busy machine ten times longer. The limit is process-wide while ``fn`` runs.

    threadpoolctl limits the libraries loaded when the limit is set, and SciPy ships its own
    OpenBLAS, apart from NumPy's, loaded with ``scipy.linalg``: it is loaded first (the fits
    import it anyway, through ``scipy.optimize``), or the SVDs of ``least_squares`` would run
    on every core.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        threadpool_limits = None

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if threadpool_limits is None:  # pragma: no cover
            return fn(*args, **kwargs)
        import_module("scipy.linalg")  # SciPy's own BLAS, loaded before the limit is set
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper


@dataclass(frozen=True, eq=False)
class Bank:
    """The regressors of one candidate delay over the whole record (rows = output samples)."""

    xd: np.ndarray  # the delayed input
    H: np.ndarray  # play outputs, (n, n_play)
    C: np.ndarray  # creep (low-pass) outputs, (n, n_creep)


def bank(x, delay: float, dt: float, x_off: float, r, y0, taus) -> Bank:
    """Play and creep regressors of ``x`` delayed by ``delay`` seconds (``taus`` may be empty)."""
    xd = delayed(x, delay, dt)
    u = xd - x_off
    H = np.empty((x.size, r.size))
    kernels.play_bank(u, r, np.array(y0, dtype=float), H)
    taus = np.asarray(taus, dtype=float).reshape(-1)
    C = lowpass_bank(u, taus, dt)[0] if taus.size else np.empty((x.size, 0))
    return Bank(xd=xd, H=H, C=C)


def differenced(H: np.ndarray) -> np.ndarray:
    """``H_i - H_{i+1}`` (last column kept): the play regressors of the cumulative slopes."""
    return H - np.concatenate([H[:, 1:], np.zeros((H.shape[0], 1))], axis=1)


def from_slopes(W: np.ndarray) -> np.ndarray:
    """Weights from cumulative slopes."""
    return np.diff(W, prepend=0.0)


def _design(H: np.ndarray, C: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns: ``Hd W + C w_c - sum_{j>=1} W'_j (S_j - S_{j+1}) + c = S_0 - S_1``."""
    Sd = differenced(S)
    A = np.concatenate([differenced(H), C, -Sd[:, 1:], np.ones((H.shape[0], 1))], axis=1)
    return A, Sd[:, 0]


def linear_stage(H, C, z_rows, d_inv, z_off, lo_h, lo_s, bounded, free_offset, *, fast=False,
                 groups=None):
    """Eq. 10 by linear least squares.

    Returns the play weights, the creep weights, the forward saturation ``(d, ws)``, the output
    offset and the equation-error residual vector (the identification residual). ``fast`` solves
    the same problem on the triangular factor of a QR decomposition (unbounded first, kept when
    it satisfies the bounds, else bounded-variable least squares): the delay scan's shortcut,
    equal to the default path up to rounding. ``groups`` (one record index per row; ``z_off``
    then one value per row) gives each record its own constant in the play domain, so records
    whose output offsets differ share the weights; the output offset returned is then one per
    row (the saturation's thresholds follow the first record's constant).
    """
    S = np.empty((z_rows.size, d_inv.size))
    kernels.deadzone_bank(z_rows - z_off, d_inv, S)
    A, b = _design(H, C, S)
    n_free = int(free_offset)
    if not free_offset:
        A = A[:, :-1]
    elif groups is not None:
        n_free = int(np.max(groups)) + 1
        A = np.concatenate([A[:, :-1], np.eye(n_free)[groups]], axis=1)
    n, nc, m = H.shape[1], C.shape[1], d_inv.size - 1
    if bounded:
        lb = np.concatenate(
            [np.full(n, lo_h), np.full(nc, -np.inf), np.full(m, lo_s), [-np.inf] * n_free]
        )
        if fast:
            # The same minimiser on the square triangular factor: ||A p - b|| = ||R p - Q^T b||.
            Q, R = np.linalg.qr(A)
            p = np.linalg.solve(R, Q.T @ b)
            if not np.all(p >= lb):
                p = lsq_linear(R, Q.T @ b, bounds=(lb, np.inf), method="bvls").x
        else:
            p = lsq_linear(A, b, bounds=(lb, np.inf), method="trf", lsmr_tol="auto").x
    else:
        p = np.linalg.lstsq(A, b, rcond=None)[0]
    Wh, wc, Ws_inv = p[:n], p[n : n + nc], p[n + nc : n + nc + m]
    cs = p[n + nc + m :] if free_offset else np.zeros(1)
    c = cs[0] if groups is not None else (p[-1] if free_offset else 0.0)
    # A constant c in the play domain is a shift of the inverse saturation's origin:
    # Sat'(u + c) - c has the same slopes with thresholds d' - c (valid while d'_1 > c).
    shift = float(np.clip(c, -np.inf, 0.5 * d_inv[1]) if d_inv.size > 1 else c)
    d_shift = d_inv.copy()
    d_shift[1:] -= shift
    d, ws = invert_saturation(d_shift, from_slopes(np.concatenate([[1.0], Ws_inv])))
    if groups is not None:
        # Record k: below the first threshold the inverse is the identity, offset z_lo_k + c_k.
        shift = (cs - (c - shift))[groups] if free_offset else shift
    return from_slopes(Wh), wc, d, ws, z_off + shift, A @ p - b


def saturate(y: np.ndarray, d: np.ndarray, ws: np.ndarray) -> np.ndarray:
    """``w_s^T S_d[y]`` (eq. 7) for a whole vector, as the forward kernel computes it."""
    out = ws[0] * y
    for j in range(1, d.size):
        out = out + ws[j] * np.maximum(y - d[j], 0.0)
    return out


@dataclass(frozen=True)
class Refined:
    """What :func:`refine` found: weights, offset, and the solver's report."""

    w: np.ndarray
    wc: np.ndarray
    ws: np.ndarray
    z_offset: float | np.ndarray  # one per record with groups
    cost: float  # mean squared training output error
    status: int
    message: str
    nfev: int
    njev: int


def refine(H, C, zt, *, d, ws, w, wc, z_offset, lo_h, lo_s, bounded, free_offset,
           max_nfev=None, groups=None) -> Refined:
    """Nonlinear least squares on the output error of eq. 9 over the training rows.

    ``H``, ``C`` and ``zt`` are the training rows; ``d`` stays fixed, ``W_s0`` stays at its
    start value (the play slopes carry the scale). Analytic Jacobian (module docstring).
    ``groups`` (one record index per row, or ``None``) gives each record its own output offset
    (``z_offset`` then one value per record; ``dz/dz_off_k`` is 1 on record ``k``'s rows).
    """
    Hd = differenced(H)
    nh, nc, m = Hd.shape[1], C.shape[1], d.size - 1
    ws = np.asarray(ws, dtype=float)
    Ws0 = float(np.cumsum(ws)[0])
    # S_j - S_{j+1} for j >= 1 needs the dead-zones of y; built per evaluation.
    n_groups = 1 if groups is None else int(np.max(groups)) + 1
    n_free = n_groups if free_offset else 0

    def unpack(p):
        W = p[:nh]
        wcp = p[nh : nh + nc]
        Ws = np.concatenate([[Ws0], p[nh + nc : nh + nc + m]])
        if groups is None:
            zo = float(p[-1]) if free_offset else z_offset
        else:
            zo = p[nh + nc + m :] if free_offset else np.asarray(z_offset, dtype=float)
        return W, wcp, Ws, zo

    def per_row(zo):
        return zo if groups is None else zo[groups]

    def parts(p):
        W, wcp, Ws, zo = unpack(p)
        y = Hd @ W + (C @ wcp if nc else 0.0)
        S = np.empty((y.size, m + 2))
        S[:, 0] = y
        for j in range(1, m + 1):
            S[:, j] = np.maximum(y - d[j], 0.0)
        S[:, m + 1] = 0.0
        Sd = S[:, :-1] - S[:, 1:]
        return y, Sd, Ws, zo

    def resid(p):
        _, Sd, Ws, zo = parts(p)
        return Sd @ Ws + per_row(zo) - zt

    def jac(p):
        y, Sd, Ws, _ = parts(p)
        ws_p = from_slopes(Ws)
        slope = np.full(y.size, ws_p[0])
        for j in range(1, m + 1):
            slope += ws_p[j] * (y > d[j])
        J = np.empty((y.size, nh + nc + m + n_free))
        J[:, :nh] = slope[:, None] * Hd
        if nc:
            J[:, nh : nh + nc] = slope[:, None] * C
        J[:, nh + nc : nh + nc + m] = Sd[:, 1:]
        if free_offset and groups is None:
            J[:, -1] = 1.0
        elif free_offset:
            J[:, nh + nc + m :] = 0.0
            J[np.arange(y.size), nh + nc + m + groups] = 1.0
        return J

    W0 = np.cumsum(w)
    zo0 = ([z_offset] if groups is None else np.asarray(z_offset, dtype=float)) if free_offset else []
    p0 = np.concatenate([W0, np.asarray(wc, dtype=float), np.cumsum(ws)[1:], zo0])
    if bounded:
        lb = np.concatenate([np.full(nh, lo_h), np.full(nc, -np.inf), np.full(m, lo_s),
                             [-np.inf] * n_free])
        p0 = np.where(np.isfinite(lb), np.maximum(p0, lb * (1 + 1e-9) + 1e-15), p0)
    else:
        lb = np.full(p0.size, -np.inf)
    sol = least_squares(resid, p0, jac=jac, bounds=(lb, np.inf), method="trf", x_scale="jac",
                        max_nfev=max_nfev or 60 * p0.size)
    W, wcp, Ws, zo = unpack(sol.x)
    r = resid(sol.x)
    return Refined(
        w=from_slopes(W), wc=np.array(wcp), ws=from_slopes(Ws),
        z_offset=zo if groups is None else np.array(zo),
        cost=float(np.mean(r**2)), status=int(sol.status), message=str(sol.message),
        nfev=int(sol.nfev), njev=int(sol.njev or 0),
    )


def predict(H, C, w, wc, d, ws, z_offset) -> np.ndarray:
    """The model output from the regressors: ``Sat(H w + C w_c) + z_off``."""
    y = H @ w
    if C.shape[1]:
        y = y + C @ wc
    return saturate(y, d, ws) + z_offset
