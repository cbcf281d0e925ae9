"""Identification of the modified PI model from measured records (chapter section 3.3, eq. 10).

With the thresholds fixed, the equation error
``E = w_h^T H_r[x] - w_s'^T S_d'[z]`` is linear in the play weights and in the *inverse*
saturation weights, so a linear least-squares problem gives a first model; the inverse
saturation is then turned into the forward one by eq. 13 (the map is its own inverse).
Parametrising by cumulative slopes instead of weights turns "invertible" into simple
bounds. An optional nonlinear refinement minimises the output error of eq. 9 itself.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from . import kernels
from .alignment import AUTO, align, parse_lag
from .errors import DataError, PihystError
from .model import ModifiedPI, invert_saturation
from .operators import (
    deadzone_thresholds_uniform,
    thresholds_importance,
    thresholds_uniform,
)

MODES = ("invertible", "unconstrained")
SPACINGS = ("uniform", "importance")
INITIAL_STATES = ("auto", "zero", "loop-bottom")


@dataclass(frozen=True, eq=False)
class FitResult:
    """What :func:`fit` returns.

    Errors are ``model - measured``; ``*_pct`` figures are percent of ``output_range`` (the
    peak-to-peak measured output over the scored record, after ``skip``).
    """

    model: ModifiedPI
    mode: str
    lag: int
    skip: int
    train: slice
    holdout: slice
    output_range: float
    train_rmse: float
    train_max_error: float
    holdout_rmse: float | None
    holdout_max_error: float | None
    refined: bool
    x: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)

    @property
    def residuals(self) -> np.ndarray:
        """``fitted - measured`` over the whole aligned record (skipped samples included)."""
        return self.fitted - self.measured

    @property
    def train_residuals(self) -> np.ndarray:
        return self.residuals[self.train]

    @property
    def holdout_residuals(self) -> np.ndarray:
        return self.residuals[self.holdout]

    def _pct(self, v: float | None) -> float | None:
        return None if v is None else 100.0 * v / self.output_range

    @property
    def train_rmse_pct(self) -> float:
        return self._pct(self.train_rmse)

    @property
    def train_max_error_pct(self) -> float:
        return self._pct(self.train_max_error)

    @property
    def holdout_rmse_pct(self) -> float | None:
        return self._pct(self.holdout_rmse)

    @property
    def holdout_max_error_pct(self) -> float | None:
        return self._pct(self.holdout_max_error)

    @property
    def initial_state(self) -> str:
        """``"zero"``, ``"loop-bottom"`` or ``"given"``: the play states at the first sample."""
        if not np.any(self.model.y0):
            return "zero"
        return "loop-bottom" if np.array_equal(self.model.y0, self.model.r) else "given"

    def summary(self) -> dict:
        """The figures as a JSON-ready dict (the CLI's ``--json``)."""
        m = self.model
        return {
            "mode": self.mode,
            "initial_state": self.initial_state,
            "n_play": m.n_play,
            "n_deadzone": m.n_deadzone,
            "lag_samples": self.lag,
            "skip_samples": self.skip,
            "train_samples": self.train.stop - self.train.start,
            "holdout_samples": self.holdout.stop - self.holdout.start,
            "refined": self.refined,
            "output_range": self.output_range,
            "train_rmse": self.train_rmse,
            "train_rmse_pct": self.train_rmse_pct,
            "train_max_error": self.train_max_error,
            "train_max_error_pct": self.train_max_error_pct,
            "holdout_rmse": self.holdout_rmse,
            "holdout_rmse_pct": self.holdout_rmse_pct,
            "holdout_max_error": self.holdout_max_error,
            "holdout_max_error_pct": self.holdout_max_error_pct,
            "well_conditioned": m.is_well_conditioned,
            "slopes": m.slopes.tolist(),
            "saturation_slopes": m.saturation_slopes.tolist(),
        }

    def report(self) -> str:
        """A readable report of the fit."""
        m = self.model
        u = m.output_unit
        lines = [
            f"modified PI, {m.n_play} play + {m.n_deadzone} dead-zone operators, mode {self.mode}"
            + (", refined" if self.refined else ""),
            f"lag {self.lag} samples ({self.lag * m.dt * 1e3:.3g} ms), skipped {self.skip} samples, "
            f"initial play states: {self.initial_state}",
            f"output range {self.output_range:.6g} {u}",
            f"train   ({self.train.stop - self.train.start} samples): rmse {self.train_rmse:.4g} {u} "
            f"({self.train_rmse_pct:.3f} %), max {self.train_max_error:.4g} {u} "
            f"({self.train_max_error_pct:.3f} %)",
        ]
        if self.holdout_rmse is not None:
            lines.append(
                f"holdout ({self.holdout.stop - self.holdout.start} samples): rmse "
                f"{self.holdout_rmse:.4g} {u} ({self.holdout_rmse_pct:.3f} %), max "
                f"{self.holdout_max_error:.4g} {u} ({self.holdout_max_error_pct:.3f} %)"
            )
        else:
            lines.append("holdout: none (all samples used for training)")
        lines.append("play slopes W_h: " + " ".join(f"{v:.4g}" for v in m.slopes))
        lines.append("saturation slopes W_s: " + " ".join(f"{v:.4g}" for v in m.saturation_slopes))
        problems = m.conditioning_problems()
        lines.append(
            "conditioning: well-conditioned, eq. 13 inverse is exact"
            if not problems
            else "conditioning: ILL-CONDITIONED: " + "; ".join(problems)
        )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()

    def to_json(self) -> str:
        return json.dumps(self.summary(), indent=2)


def _check_record(x, z) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if x.ndim != 1 or z.ndim != 1:
        raise DataError(f"input and output must be 1-D; got shapes {x.shape} and {z.shape}")
    if x.size != z.size:
        raise DataError(f"input and output must have the same length; got {x.size} and {z.size}")
    for name, a in (("input", x), ("output", z)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"the {name} has {bad.size} non-finite value(s) (NaN or inf), first at sample "
                f"{bad[0]}; clean or drop those rows"
            )
    return np.ascontiguousarray(x), np.ascontiguousarray(z)


def _design(H: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns for slopes: ``H D W - sum_{j>=1} W'_j (S_j - S_{j+1}) + c = S_0 - S_1``."""
    Hd = H - np.concatenate([H[:, 1:], np.zeros((H.shape[0], 1))], axis=1)
    Sd = S - np.concatenate([S[:, 1:], np.zeros((S.shape[0], 1))], axis=1)
    A = np.concatenate([Hd, -Sd[:, 1:], np.ones((H.shape[0], 1))], axis=1)
    return A, Sd[:, 0]


def _from_slopes(W: np.ndarray) -> np.ndarray:
    return np.diff(W, prepend=0.0)


def _linear_stage(H, z_rows, d_inv, z_off, lo_h, lo_s, bounded, free_offset):
    """Eq. 10 by linear least squares; returns play weights, forward (d, ws) and z offset."""
    S = np.empty((z_rows.size, d_inv.size))
    kernels.deadzone_bank(z_rows - z_off, d_inv, S)
    A, b = _design(H, S)
    if not free_offset:
        A = A[:, :-1]
    n, m = H.shape[1], d_inv.size - 1
    if bounded:
        lb = np.concatenate([np.full(n, lo_h), np.full(m, lo_s), [-np.inf] * free_offset])
        p = lsq_linear(A, b, bounds=(lb, np.inf), method="trf", lsmr_tol="auto").x
    else:
        p = np.linalg.lstsq(A, b, rcond=None)[0]
    Wh, Ws_inv = p[:n], p[n : n + m]
    c = p[-1] if free_offset else 0.0
    # A constant c in the play domain is a shift of the inverse saturation's origin:
    # Sat'(u + c) - c has the same slopes with thresholds d' - c (valid while d'_1 > c).
    shift = float(np.clip(c, -np.inf, 0.5 * d_inv[1]) if d_inv.size > 1 else c)
    d_shift = d_inv.copy()
    d_shift[1:] -= shift
    d, ws = invert_saturation(d_shift, _from_slopes(np.concatenate([[1.0], Ws_inv])))
    return _from_slopes(Wh), d, ws, z_off + shift


def fit(
    x,
    z,
    *,
    n_play: int = 10,
    n_deadzone: int = 4,
    mode: str = "invertible",
    spacing: str = "uniform",
    r=None,
    d=None,
    lag: int | str = 0,
    max_lag: int = 50,
    skip: int = 0,
    train_fraction: float = 1.0,
    train_samples: int | None = None,
    refine: bool = True,
    x_offset: float | str = "auto",
    z_offset: float | str = "auto",
    y0: str = "auto",
    eps: float = 1e-3,
    dt: float = 1e-3,
    input_unit: str = "um",
    output_unit: str = "um",
) -> FitResult:
    """Identify a modified PI model from a measured (input, output) record.

    Parameters
    ----------
    x, z : measured input and output, same length, sampled every ``dt`` seconds.
    n_play, n_deadzone : number of play (``n + 1``) and dead-zone (``m + 1``) operators;
        ``n_deadzone = 1`` is the classical PI model.
    mode : ``"invertible"`` bounds every cumulative slope below by ``eps`` times the record's
        mean gain, so eq. 13 is exact; ``"unconstrained"`` may return non-positive slopes.
    spacing : play thresholds ``"uniform"`` or ``"importance"``; or pass ``r`` (and ``d``,
        dead-zone thresholds in output units above the output minimum) explicitly.
    lag : integer samples by which the output lags the input, or ``"auto"`` (0..``max_lag``,
        chosen by training error).
    skip : samples of start-up transient left out of the fit (the model still runs over them).
    train_fraction, train_samples : the training window after ``skip`` (fraction of the rest,
        or a number of samples); what follows it is the hold-out.
    refine : follow the linear solution with a nonlinear least-squares fit of eq. 9's output error.
    x_offset : input offset; ``"auto"`` uses the input minimum when the input goes negative
        (a bipolar actuator), else 0 (a one-sided actuator starting de-energised).
    z_offset : output offset the dead-zone thresholds ``d`` are measured from in the linear
        stage; ``"auto"`` starts from the training output's minimum and lets the fit move it.
        A number fixes it.
    y0 : the play states at the record's first sample. ``"zero"`` is the chapter's usual
        ``y0 = 0`` (eq. 2): an actuator that was never driven. ``"loop-bottom"`` is ``y0_i = r_i``,
        where every play sits after a descent to the input offset: a stack that has been cycled
        and then switched off rests at the bottom of its major loop. ``"auto"`` keeps whichever
        describes the record from its first sample to the end of training better; the loop
        itself, once the input has covered its range, does not depend on it.

    Returns
    -------
    FitResult
    """
    x, z = _check_record(x, z)
    if mode not in MODES:
        raise PihystError(f"`mode` must be one of {MODES}; got {mode!r}")
    if spacing not in SPACINGS:
        raise PihystError(f"`spacing` must be one of {SPACINGS}; got {spacing!r}")
    for name, v in (("n_play", n_play), ("n_deadzone", n_deadzone)):
        if int(v) != v or v < 1:
            raise PihystError(f"`{name}` must be a positive integer; got {v}")
    if not (np.isfinite(dt) and dt > 0):
        raise PihystError(f"`dt` must be positive; got {dt}")
    if isinstance(skip, bool) or int(skip) != skip or skip < 0:
        raise PihystError(f"`skip` must be a non-negative number of samples; got {skip}")
    if not 0 < train_fraction <= 1:
        raise PihystError(f"`train_fraction` must be in (0, 1]; got {train_fraction}")
    skip = int(skip)

    if isinstance(y0, str) and y0 not in INITIAL_STATES:
        raise PihystError(f"`y0` must be one of {INITIAL_STATES}; got {y0!r}")
    if not (z_offset == "auto" or (isinstance(z_offset, (int, float)) and np.isfinite(z_offset))):
        raise PihystError(f'`z_offset` must be a number or "auto"; got {z_offset!r}')
    if x_offset == "auto":
        x_off = float(min(x.min(), 0.0))
    elif isinstance(x_offset, (int, float)) and np.isfinite(x_offset):
        x_off = float(x_offset)
    else:
        raise PihystError(f'`x_offset` must be a number or "auto"; got {x_offset!r}')

    # Thresholds from the part of the record that is fitted.
    xs = x[skip:] - x_off
    if xs.size < 4 * (n_play + n_deadzone):
        raise DataError(
            f"only {xs.size} samples after skipping {skip}; need at least "
            f"{4 * (n_play + n_deadzone)} for {n_play} play and {n_deadzone} dead-zone operators"
        )
    x_span = float(np.ptp(xs))
    if x_span <= 0:
        raise DataError("the input is constant after the skipped samples; it must move to fit hysteresis")
    if r is None:
        r = (thresholds_uniform if spacing == "uniform" else thresholds_importance)(x_span, n_play)
    r = np.asarray(r, dtype=float)
    lag = parse_lag(lag, max_lag=None)
    lags = range(max_lag + 1) if lag == AUTO else [lag]
    if isinstance(y0, str):
        states = {"zero": [np.zeros(r.size)], "loop-bottom": [r.copy()]}.get(
            y0, [np.zeros(r.size), r.copy()]
        )
    else:
        states = [np.asarray(y0, dtype=float)]
    chosen = None
    for s0 in states:
        H_full = np.empty((x.size, r.size))
        kernels.play_bank(x - x_off, r, s0.copy(), H_full)
        best = None
        for L in lags:
            cand = _fit_at_lag(
                x, z, H_full, r, s0, int(L), skip, train_fraction, train_samples, d, n_deadzone,
                mode, eps, x_off, z_offset, dt, input_unit, output_unit,
            )
            if best is None or cand[0] < best[0]:
                best = cand
        _, L, model, train, _ = best
        # The start-up (skipped samples included) is what tells the initial states apart.
        early = model(x[: train.stop])[: train.stop - L] - z[L : train.stop]
        score = float(np.mean(early**2))
        if chosen is None or score < chosen[0]:
            chosen = (score, best)
    _, L, model, train, holdout = chosen[1]
    xa, za = align(x, z, L)
    refined = False
    if refine:
        model = _refine(model, xa, za, train, mode, eps, free_offset=z_offset == "auto")
        refined = True
    fitted = model(xa)
    return _result(model, mode, L, skip, train, holdout, xa, za, fitted, refined)


def _windows(n: int, skip: int, train_fraction: float, train_samples: int | None):
    rest = n - skip
    n_train = int(train_samples) if train_samples is not None else round(rest * train_fraction)
    if train_samples is not None and (int(train_samples) != train_samples or train_samples < 1):
        raise PihystError(f"`train_samples` must be a positive integer; got {train_samples}")
    n_train = min(max(n_train, 1), rest)
    return slice(skip, skip + n_train), slice(skip + n_train, n)


def _fit_at_lag(x, z, H_full, r, y0, L, skip, train_fraction, train_samples, d, n_deadzone,
                mode, eps, x_off, z_offset, dt, input_unit, output_unit):
    n = x.size - L
    if n - skip < 4 * (r.size + n_deadzone):
        raise DataError(f"lag {L} leaves too few samples after the skip")
    za = align(x, z, L)[1]
    train, holdout = _windows(n, skip, train_fraction, train_samples)
    zt = za[train]
    z_lo = float(zt.min()) if z_offset == "auto" else float(z_offset)
    z_span = float(np.ptp(zt))
    if z_span <= 0:
        raise DataError("the output is constant over the training window; nothing to fit")
    if d is None:
        d_inv = deadzone_thresholds_uniform(z_span, n_deadzone)
    else:
        d_inv = np.asarray(d, dtype=float)
    gain = z_span / max(float(np.ptp(x[train])), 1e-300)
    lo = eps * gain
    H = H_full[:n][train]
    w, dd, ws, z_off = _linear_stage(H, zt, d_inv, z_lo, lo, eps, mode == "invertible",
                                     z_offset == "auto")
    model = ModifiedPI(
        r=r, w=w, y0=y0, d=dd, ws=ws, dt=dt, x_offset=x_off, z_offset=z_off,
        input_unit=input_unit, output_unit=output_unit,
    )
    err = model(x[:n])[train] - zt
    return float(np.sqrt(np.mean(err**2))), L, model, train, holdout


def _refine(model: ModifiedPI, x, z, train, mode, eps, *, free_offset: bool) -> ModifiedPI:
    """Nonlinear least squares on the output error of eq. 9 (slopes, saturation, free offset)."""
    nh = model.n_play
    zt = z[train]
    gain = float(np.ptp(zt)) / max(float(np.ptp(x[train])), 1e-300)
    starts = [model]
    if model.n_deadzone > 1:
        # The classical PI is a special case: starting from it too guarantees that the
        # modified model is never worse than the classical one on the training window.
        cls = fit_classical_start(model, x, zt, train, free_offset=free_offset)
        if cls is not None:
            starts.append(cls)

    n_free = int(free_offset)

    def unpack(p, base):
        Wh = p[:nh]
        Ws = np.concatenate([[base.saturation_slopes[0]], p[nh : p.size - n_free]])
        z_off = float(p[-1]) if free_offset else base.z_offset
        return base.replace(w=_from_slopes(Wh), ws=_from_slopes(Ws), z_offset=z_off)

    best, best_cost = None, np.inf
    for base in starts:
        p0 = np.concatenate([base.slopes, base.saturation_slopes[1:], [base.z_offset] * n_free])
        if mode == "invertible":
            lb = np.concatenate(
                [np.full(nh, eps * gain), np.full(base.n_deadzone - 1, eps), [-np.inf] * n_free]
            )
            p0 = np.where(np.isfinite(lb), np.maximum(p0, lb * (1 + 1e-9) + 1e-15), p0)
        else:
            lb = np.full(p0.size, -np.inf)

        def resid(p, base=base):
            return unpack(p, base)(x)[train] - zt

        sol = least_squares(resid, p0, bounds=(lb, np.inf), method="trf", x_scale="jac",
                            max_nfev=60 * p0.size)
        cand = unpack(sol.x, base)
        cost = float(np.mean(resid(sol.x) ** 2))
        if cost < best_cost:
            best, best_cost = cand, cost
    return best


def fit_classical_start(model: ModifiedPI, x, zt, train, *, free_offset: bool = True):
    """Least-squares classical PI (unit saturation) on the same thresholds, as a start point."""
    H = np.empty((x.size, model.n_play))
    kernels.play_bank(x - model.x_offset, model.r, model.y0.copy(), H)
    if free_offset:
        sol = np.linalg.lstsq(np.column_stack([H[train], np.ones(zt.size)]), zt, rcond=None)[0]
        w, z_off = sol[:-1], float(sol[-1])
    else:
        z_off = model.z_offset
        w = np.linalg.lstsq(H[train], zt - z_off, rcond=None)[0]
    if not (np.all(np.isfinite(w)) and np.isfinite(z_off)):
        return None
    return model.replace(w=w, z_offset=z_off, ws=_from_slopes(np.ones(model.n_deadzone)))


def _stats(e: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e)))


def _result(model, mode, L, skip, train, holdout, xa, za, fitted, refined) -> FitResult:
    e = fitted - za
    tr = _stats(e[train])
    ho = _stats(e[holdout]) if holdout.stop > holdout.start else (None, None)
    span = float(np.ptp(za[skip:]))
    return FitResult(
        model=model, mode=mode, lag=L, skip=skip, train=train, holdout=holdout,
        output_range=span, train_rmse=tr[0], train_max_error=tr[1],
        holdout_rmse=ho[0], holdout_max_error=ho[1], refined=refined,
        x=xa, measured=za, fitted=fitted,
    )
