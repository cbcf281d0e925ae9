"""Identification of the rate-dependent modified PI model (chapter section 4.2, eq. 17, Fig. 11).

Constant-rate records give one set of play slopes each (least squares on the play outputs,
with the measured output mapped back through the saturation inverse, eq. 13); straight lines
of the slopes against rate give ``W_hat`` and ``c`` of eq. 17 (``method="lines"``), or one
joint least-squares fit over all records gives them directly (``method="joint"``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from ..errors import DataError, IllConditionedError, PihystError
from ..identification._delay import check_fit_delay, delay_bound, scan_delay
from ..identification._solver import single_thread_blas
from ..model import _kernels as kernels
from ..model._delay import delayed, history_length
from ..model._modified import ModifiedPI, invert_saturation
from ..progress import Progress
from ..validate import is_number, sample_period
from . import _kernels as rate_kernels
from ._model import RateDependentPI, check_v_max, record_rate

__all__ = ["RATE_FIT_METHODS", "RateFitResult", "fit_rate"]


#: The ways :func:`fit_rate` finds ``W_hat`` and ``c``.
RATE_FIT_METHODS = ("lines", "joint")


@dataclass(frozen=True, eq=False)
class RateFitResult:
    """What :func:`fit_rate` returns: the model, the per-rate slopes and the lines (Fig. 11).

    ``slopes_per_rate[k, i]`` is ``W_hi`` identified on record ``k`` at rate ``rates[k]``;
    ``intercepts`` (``W_hat_i``) and ``coefficients`` (``c_i``) are the straight lines of eq. 17
    through them (Fig. 11), ``r_squared[i]`` the fraction of the per-rate variation of ``W_hi``
    the line explains (1 when the slope does not vary and the line is exact). With
    ``method="lines"`` the model's ``W_hat`` and ``c`` are those lines; with ``"joint"`` they
    come from the joint fit (``model.W_hat``, ``model.c``) and the lines stay for Fig. 11.
    ``record_rmse[k]`` is the output rmse of the per-record slopes on record ``k``,
    ``line_rmse[k]`` that of the returned rate-dependent model.
    """

    model: RateDependentPI
    rates: np.ndarray
    slopes_per_rate: np.ndarray
    intercepts: np.ndarray
    coefficients: np.ndarray
    r_squared: np.ndarray
    record_rmse: np.ndarray
    line_rmse: np.ndarray
    positive: bool
    lag: int
    skip: int
    method: str = "lines"
    delay: float = 0.0
    delay_uncertainty: float = math.nan
    delay_method: str = "given"

    def line(self, v) -> np.ndarray:
        """The fitted slopes ``W_hat + c v`` at rates ``v`` (rows), for drawing Fig. 11."""
        v = np.asarray(v, dtype=float)
        return self.intercepts + self.coefficients * v[..., None]

    def summary(self) -> dict:
        """The figures as a JSON-ready dict."""
        return {
            "n_play": self.model.n_play,
            "n_records": int(self.rates.size),
            "rates": self.rates.tolist(),
            "v_max": self.model.v_max,
            "slopes_per_rate": self.slopes_per_rate.tolist(),
            "intercepts": self.intercepts.tolist(),
            "coefficients": self.coefficients.tolist(),
            "r_squared": self.r_squared.tolist(),
            "record_rmse": self.record_rmse.tolist(),
            "line_rmse": self.line_rmse.tolist(),
            "positive": self.positive,
            "method": self.method,
            "model_W_hat": self.model.W_hat.tolist(),
            "model_c": self.model.c.tolist(),
            "lag_samples": self.lag,
            "skip_samples": self.skip,
            "delay": self.delay,
            "delay_uncertainty": self.delay_uncertainty if math.isfinite(self.delay_uncertainty) else None,
            "delay_method": self.delay_method,
            "well_conditioned": self.model.is_well_conditioned,
        }

    def to_json(self) -> str:
        return json.dumps(self.summary(), indent=2)

    def report(self) -> str:
        """A readable report: the lines of eq. 17 with R^2, and the errors per rate."""
        m = self.model
        ru = f"{m.input_unit}/s"
        lines = [
            f"rate-dependent modified PI, {m.n_play} play + {m.n_deadzone} dead-zone operators, "
            f"{self.rates.size} records at {self.rates.min():.4g}-{self.rates.max():.4g} {ru}"
            f" (v_max {m.v_max:.4g} {ru})" + (", slopes kept positive" if self.positive else ""),
            f"delay {self.delay * 1e3:.4g} ms = {self.delay / m.dt:.3g} samples"
            + (f" +- {self.delay_uncertainty * 1e3:.2g} ms" if math.isfinite(self.delay_uncertainty) else "")
            + f" ({'estimated' if self.delay_method == 'auto' else 'given'}); records aligned by it",
            "per-rate lines (Fig. 11)" + ("" if self.method == "lines" else
                                            "; model from the joint fit in the last two columns"),
            f"{'i':>3} {'r_i':>10} {'W_hat_i':>11} {'c_i':>12} {'R^2':>8} {'spread':>9}"
            + ("" if self.method == "lines" else f" {'model W_hat':>11} {'model c':>12}"),
        ]
        # A slope that hardly moves with rate has a low R^2 and a small spread (max - min).
        spread = np.ptp(self.slopes_per_rate, axis=0)
        for i in range(m.n_play):
            joint = "" if self.method == "lines" else f" {m.W_hat[i]:>11.5g} {m.c[i]:>12.4e}"
            lines.append(
                f"{i:>3} {m.r[i]:>10.4g} {self.intercepts[i]:>11.5g} {self.coefficients[i]:>12.4e} "
                f"{self.r_squared[i]:>8.4f} {spread[i]:>9.3g}{joint}"
            )
        lines.append(f"{'rate':>10} {'rmse at rate':>14} {'rmse of model':>14}  ({m.output_unit})")
        for v, e1, e2 in zip(self.rates, self.record_rmse, self.line_rmse, strict=True):
            lines.append(f"{v:>10.4g} {e1:>14.4g} {e2:>14.4g}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()


def _parse_records(records, rates, dt) -> list[tuple[np.ndarray, np.ndarray, float | None]]:
    if isinstance(records, Mapping) or not isinstance(records, Sequence) or not records:
        raise DataError("`records` must be a non-empty list of (x, z) pairs or {'x', 'z'} dicts")
    out = []
    for k, rec in enumerate(records):
        if isinstance(rec, Mapping):
            if "x" not in rec or "z" not in rec:
                raise DataError(f"record {k} must have keys 'x' and 'z'; got {sorted(rec)}")
            x, z, v = rec["x"], rec["z"], rec.get("rate")
        elif isinstance(rec, Sequence) and len(rec) in (2, 3):
            x, z, v = rec[0], rec[1], rec[2] if len(rec) == 3 else None
        else:
            raise DataError(f"record {k} must be an (x, z) pair, (x, z, rate) or a dict")
        x = np.asarray(x, dtype=float)
        z = np.asarray(z, dtype=float)
        if x.ndim != 1 or x.shape != z.shape:
            raise DataError(
                f"record {k}: x and z must be 1-D of the same length; got {x.shape} and {z.shape}"
            )
        for name, a in (("x", x), ("z", z)):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise DataError(f"record {k}: {name} is not finite at sample {bad[0]}")
        out.append((x, z, v))
    if rates is not None:
        rates = np.asarray(rates, dtype=float).reshape(-1)
        if rates.size != len(out):
            raise DataError(f"`rates` must hold one rate per record ({len(out)}); got {rates.size}")
        out = [(x, z, float(v)) for (x, z, _), v in zip(out, rates, strict=True)]
    return out


@single_thread_blas
def fit_rate(
    records,
    *,
    base: ModifiedPI | None = None,
    r=None,
    d=None,
    ws=None,
    y0=None,
    rates=None,
    x_offset: float | None = None,
    z_offset: float | None = None,
    dt: float | None = None,
    lag: int = 0,
    delay: float | str | None = None,
    max_delay: float | None = None,
    skip: int = 0,
    positive: bool = True,
    eps: float = 1e-3,
    v_max: float | None = None,
    method: str = "lines",
    input_unit: str | None = None,
    output_unit: str | None = None,
    progress=None,
) -> RateFitResult:
    """Identify a rate-dependent modified PI model from constant-rate records (section 4.2).

    With the thresholds ``r``, ``d`` and the saturation weights ``ws`` fixed, the measured
    output is mapped back through the exact saturation inverse (eq. 13), and the play slopes
    of each record follow by linear least squares on the play outputs of its input. Then a
    straight line per slope against rate gives ``W_hat_i`` and ``c_i`` (eq. 17, Fig. 11).

    Parameters
    ----------
    records : list of ``(x, z)``, ``(x, z, rate)`` or ``{"x", "z"[, "rate"]}``: input (output
        units through the nominal gain) and measured output of sawtooth or triangle runs.
    base : a rate-independent model whose ``r``, ``d``, ``ws``, offsets, ``dt`` and units are
        used (each can be overridden by the keywords below).
    r, d, ws : play thresholds, dead-zone thresholds and saturation weights, held fixed.
    y0 : initial play states of the returned model (default: ``base.y0``, else zeros). Each
        record's play operators start at the record's first input (at rest).
    rates : one rate per record (input units per second); default :func:`record_rate`.
    x_offset, z_offset, dt, input_unit, output_unit : as for :class:`RateDependentPI`.
    lag : samples by which the output lags the input (an alias: ``delay = lag * dt``).
    delay : the loop delay in seconds (fractional), or ``"auto"``: the delay minimising the
        summed residual of the per-record least-squares fits, by the coarse-to-fine scan of
        :mod:`pihyst.identification` over ``[0, max_delay]`` (default 50 samples or 50 ms,
        whichever is longer), with its uncertainty from the curvature of that residual. Default
        ``None``: ``base.delay`` with a base model, else ``lag * dt``. The records are aligned
        by the delay (each input delayed by it) before the per-rate fits, and the returned
        model carries it.
    skip : start-up samples of each record left out of the regressions (the play operators
        still run over them).
    progress : ``progress(fraction, stage)`` (:mod:`pihyst.progress`).
    positive : fit each line by its values at zero rate and at ``v_max``, bounded below by
        ``eps`` times the records' mean gain, so every slope stays positive over ``[0, v_max]``
        and the inverse exists; ``False`` gives plain least-squares lines.
    v_max : top of the rate range (default: the largest record rate).
    method : how the model's ``W_hat`` and ``c`` are found.

        ``"lines"`` (the chapter's section 4.2): slopes per record, then a straight line per
        slope against the record rates (Fig. 11).

        ``"joint"``: one linear least-squares fit of ``(W_hat, c)`` over all records at
        once, on the same equation error as the per-record fits but with each sample's own
        input rate ``v(k) = |x(k) - x(k-1)| / T`` (clipped to ``v_max``): the play part
        ``sum_i W_i(v(k)) (H_i - H_{i+1})`` with ``W_i(v) = W_hat_i + c_i v`` (eq. 17-18) is
        linear in ``(W_hat, c)``. Parametrised by the slopes at zero rate and at ``v_max``,
        ``positive`` bounds both ends, so the positivity bound acts inside the fit instead
        of on lines drawn through per-rate estimates. Every record weighs the same. It fits
        the model that the controller runs (slopes that follow the instantaneous rate,
        including the reversals and the ramp of each record), where the lines fit the
        per-rate slopes. The records can be any signals, not only constant-rate ones.

        Either way, ``slopes_per_rate``, ``intercepts``, ``coefficients`` and ``r_squared``
        of the result are the per-record slopes and their lines (Fig. 11).

    Returns
    -------
    RateFitResult
    """
    if base is not None and not isinstance(base, ModifiedPI):
        raise PihystError(f"`base` must be a ModifiedPI; got {type(base).__name__}")

    def pick(value, attr, default):
        if value is not None:
            return value
        return getattr(base, attr) if base is not None else default

    r = pick(r, "r", None)
    d = pick(d, "d", np.zeros(1))
    ws = pick(ws, "ws", np.ones(1))
    if r is None:
        raise PihystError("pass the play thresholds `r` (or a `base` model to take them from)")
    dt = sample_period(pick(dt, "dt", 1e-3), error=PihystError)
    x_off = float(pick(x_offset, "x_offset", 0.0))
    z_off = float(pick(z_offset, "z_offset", 0.0))
    for name, v in (("lag", lag), ("skip", skip)):
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise PihystError(f"`{name}` must be a non-negative number of samples; got {v!r}")
    if not (np.isfinite(eps) and eps > 0):
        raise PihystError(f"`eps` must be a positive number; got {eps}")
    if method not in RATE_FIT_METHODS:
        raise PihystError(f"`method` must be one of {RATE_FIT_METHODS}; got {method!r}")
    lag, skip = int(lag), int(skip)
    # The model validates r, d, ws (and the saturation inverse needs positive slopes).
    probe = ModifiedPI(r=r, w=np.ones(len(np.atleast_1d(r))), d=d, ws=ws, dt=dt,
                       x_offset=x_off, z_offset=z_off)
    r, d, ws = probe.r, probe.d, probe.ws
    if np.any(probe.saturation_slopes <= 0):
        raise IllConditionedError(
            f"the saturation slopes {probe.saturation_slopes.tolist()} must all be positive to "
            "map the measured output back through the saturation inverse (eq. 13)",
            part="saturation",
        )
    d_inv, ws_inv = invert_saturation(d, ws)
    parsed = _parse_records(records, rates, dt)
    if len(parsed) < 2:
        raise DataError(f"fitting lines against rate needs records at 2 or more rates; got {len(parsed)}")

    n = r.size
    prog = Progress(progress)
    est = None
    shortest = min(x.size for x, _, _ in parsed)
    if max_delay is not None:
        if not (is_number(max_delay) and max_delay >= 0):
            raise PihystError(f"`max_delay` must be a number of seconds >= 0; got {max_delay!r}")
        check_fit_delay(float(max_delay), dt, shortest, name="max_delay")
    if delay is None:
        D = float(getattr(base, "delay", 0.0)) if (base is not None and lag == 0) else lag * dt
    elif isinstance(delay, str) and delay.strip().lower() == "auto":
        with prog.stage("delay scan", 0.8) as sub:
            est = _scan_rate_delay(parsed, r, d_inv, ws_inv, x_off, z_off, dt, skip, max_delay, sub)
        D = est.samples * dt
    elif is_number(delay) and delay >= 0 and lag == 0:
        D = float(delay)
    else:
        raise PihystError(f'`delay` must be "auto", None or seconds >= 0 (and not with `lag`); got {delay!r}')
    check_fit_delay(D, dt, shortest, name="lag * dt" if delay is None and lag else "delay")
    L = history_length(D, dt)
    rate_list, slopes, gains, aligned, regressions = [], [], [], [], []
    for k, (x, z, v) in enumerate(parsed):
        xa, za = _aligned(x, z, D, dt)
        if xa.size - skip < 2 * n:
            raise DataError(
                f"record {k}: {xa.size - skip} samples after a delay of {L} samples and skip {skip}; "
                f"need at least {2 * n} for {n} play slopes"
            )
        v = record_rate(xa, dt) if v is None else float(v)
        if not (np.isfinite(v) and v >= 0):
            raise DataError(f"record {k}: the rate must be a finite number >= 0; got {v}")
        H = np.empty((xa.size, n))
        kernels.play_bank(xa - x_off, r, np.full(n, xa[0] - x_off), H)
        Q = (H - np.concatenate([H[:, 1:], np.zeros((xa.size, 1))], axis=1))[skip:]
        u = np.empty((za.size, d_inv.size))
        kernels.deadzone_bank(za - z_off, d_inv, u)
        target = (u @ ws_inv)[skip:]
        travel = float(np.ptp(xa[skip:]))
        if np.linalg.matrix_rank(Q) < n:
            idle = [i for i in range(n) if 2 * r[i] >= travel]
            raise DataError(
                f"record {k} (rate {v:.4g}) does not determine every play slope: its input "
                f"travel {travel:.4g} does not exceed 2 r_i for operator(s) {idle or 'none'}; "
                "use records that cover the identified input range"
            )
        W, *_ = np.linalg.lstsq(Q, target, rcond=None)
        rate_list.append(v)
        slopes.append(W)
        gains.append(float(np.ptp(za[skip:])) / max(travel, 1e-300))
        aligned.append((xa, za, v))
        regressions.append((Q, target, xa))
    rates_arr = np.array(rate_list)
    S = np.array(slopes)
    if np.ptp(rates_arr) <= 0:
        raise DataError(f"the records must be at 2 or more different rates; got {rates_arr.tolist()}")
    top = float(rates_arr.max()) if v_max is None else check_v_max(v_max)
    if not np.isfinite(top):
        raise PihystError(f"`v_max` must be finite for a fitted model; got {v_max!r}")
    lower = eps * float(np.mean(gains)) if positive else None
    intercepts, coefs = _fit_lines(rates_arr, S, top, lower)
    fitted = intercepts + coefs * rates_arr[:, None]
    ss_res = np.sum((S - fitted) ** 2, axis=0)
    ss_tot = np.sum((S - S.mean(axis=0)) ** 2, axis=0)
    scale = np.maximum(np.max(np.abs(S), axis=0), 1e-300)
    exact = ss_res <= (1e-12 * scale) ** 2 * rates_arr.size
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(exact, 1.0, 1.0 - ss_res / ss_tot)
    W_hat, c = (intercepts, coefs)
    if method == "joint":
        W_hat, c = _fit_joint(regressions, r, skip, dt, top, lower)
    model = RateDependentPI(
        r=r, w=np.diff(W_hat, prepend=0.0), y0=pick(y0, "y0", np.zeros(n)), d=d, ws=ws,
        dt=dt, x_offset=x_off, z_offset=z_off,
        input_unit=pick(input_unit, "input_unit", "um"),
        output_unit=pick(output_unit, "output_unit", "um"), c=c, v_max=top,
        **({"delay": D} if D else {}),
    )
    record_rmse, line_rmse = [], []
    undelayed = model.replace(delay=0.0) if D else model
    for (xa, za, _), W in zip(aligned, S, strict=True):
        start = undelayed.replace(y0=np.full(n, xa[0] - x_off))
        frozen = ModifiedPI(r=r, w=np.diff(W, prepend=0.0), y0=start.y0, d=d, ws=ws, dt=dt,
                            x_offset=x_off, z_offset=z_off)
        record_rmse.append(float(np.sqrt(np.mean((frozen(xa) - za)[skip:] ** 2))))
        line_rmse.append(float(np.sqrt(np.mean((start(xa) - za)[skip:] ** 2))))
    prog.done()
    return RateFitResult(
        model=model, rates=rates_arr, slopes_per_rate=S, intercepts=intercepts,
        coefficients=coefs, r_squared=r2, record_rmse=np.array(record_rmse),
        line_rmse=np.array(line_rmse), positive=positive, lag=round(D / dt), skip=skip, method=method,
        delay=D, delay_uncertainty=math.nan if est is None else est.uncertainty * dt,
        delay_method="given" if est is None else "auto",
    )


def _aligned(x, z, D: float, dt: float):
    """The input delayed by ``D`` and the output, cut to the samples after the delay's history
    (for a whole number of samples exactly :func:`pihyst.identification.align`)."""
    L = history_length(D, dt)
    return delayed(x, D, dt)[L:], z[L:]


def _scan_rate_delay(parsed, r, d_inv, ws_inv, x_off, z_off, dt, skip, max_delay, sub):
    """The delay minimising the summed residual of the per-record slope fits (fixed windows)."""
    shortest = min(x.size for x, _, _ in parsed)
    if max_delay is not None:
        hi = math.ceil(max_delay / dt - 1e-9)
    else:
        hi = min(max(50, math.ceil(0.05 / dt)), math.floor(delay_bound(dt, shortest) / dt + 1e-9))
    if not hi < min(x.size for x, _, _ in parsed) - skip - 2 * r.size:
        raise DataError(f"the delay search up to {hi} samples leaves too few samples; lower max_delay")
    targets = []
    for _, z, _ in parsed:
        u = np.empty((z.size, d_inv.size))
        kernels.deadzone_bank(z - z_off, d_inv, u)
        targets.append((u @ ws_inv)[skip + hi :])

    def evaluate(q: float):
        res = []
        for (x, _, _), t in zip(parsed, targets, strict=True):
            xd = delayed(x, q * dt, dt)
            H = np.empty((x.size, r.size))
            kernels.play_bank(xd - x_off, r, np.full(r.size, xd[0] - x_off), H)
            Q = (H - np.concatenate([H[:, 1:], np.zeros((x.size, 1))], axis=1))[skip + hi :]
            W = np.linalg.lstsq(Q, t, rcond=None)[0]
            res.append(Q @ W - t)
        e = np.concatenate(res)
        return float(e @ e), e

    return scan_delay(evaluate, 0, hi, n_params=r.size * len(parsed), progress=sub)


def _fit_joint(regressions, r: np.ndarray, skip: int, dt: float, top: float, lower: float | None):
    """``(W_hat, c)`` of eq. 17 by one least-squares fit over all records (``method="joint"``).

    Each record contributes the rows ``[Q (1 - v/top), Q v/top]`` (``Q`` its play-difference
    regressors, ``v`` its per-sample input rate, clipped to ``top``) against its
    saturation-inverse target, divided by the square root of its length so every record
    weighs the same; the unknowns are the slopes at zero rate and at ``top``.
    """
    n = r.size
    rows, rhs = [], []
    for Q, target, xa in regressions:
        v = rate_kernels.reference_rates(xa, np.nan, dt, top)[skip:]
        a = (v / top)[:, None]
        scale = 1.0 / math.sqrt(target.size)
        rows.append(np.hstack([Q * (1.0 - a), Q * a]) * scale)
        rhs.append(target * scale)
    A, b = np.vstack(rows), np.concatenate(rhs)
    if lower is None:
        ends, *_ = np.linalg.lstsq(A, b, rcond=None)
    else:
        ends = lsq_linear(A, b, bounds=(lower, np.inf), method="bvls").x
    return ends[:n], (ends[n:] - ends[:n]) / top


def _fit_lines(v: np.ndarray, S: np.ndarray, top: float, lower: float | None):
    """Least-squares lines ``W_i(v) = a_i + c_i v``; with ``lower``, both ends of ``[0, top]``
    are bounded below (the line is parametrised by its values there)."""
    A = np.column_stack([1.0 - v / top, v / top])
    ends, *_ = np.linalg.lstsq(A, S, rcond=None)
    if lower is not None:
        for i in np.flatnonzero(np.any(ends < lower, axis=0)):
            ends[:, i] = lsq_linear(A, S[:, i], bounds=(lower, np.inf), method="bvls").x
    return ends[0], (ends[1] - ends[0]) / top
