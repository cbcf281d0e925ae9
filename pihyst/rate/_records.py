"""The rate-dependent model from measured records at several rates (chapter section 4, eq. 17-19).

:func:`fit_rate` without a base model or thresholds comes here (``method="output"``). The
stages, each on the records it is given (all of them, or all but one for the
leave-one-rate-out validation):

1. Structure: :func:`pihyst.fit` on the slowest record gives the thresholds ``r``, ``d``, the
   saturation, the offsets, the initial play states, the loop delay and the creep operators,
   with the same automatic rules as for one record (docs/delay-and-creep.md). An estimated
   delay is then estimated again on all the records, each with its own play slopes (the
   delay scan of ``fit_rate(delay="auto")``): on the simulated bench at 1, 10 and 19 Hz the
   slowest record's delay alone left the joint fits at 0.4-3.2 % (leave-one-rate-out mean
   1.06 % rate-dependent, 1.89 % rate-independent), the joint delay at 0.2-0.4 % (0.34 %,
   0.40 %); docs/rate-dependence.md.
2. Rate-independent joint fit: the output error of eq. 9 over all the records at once
   (the refinement of :mod:`pihyst.identification`, started from the structure's weights).
3. Rate-dependent joint fit: the output error of eq. 19 over all the records, with each
   sample's own rate (eq. 16, the delayed input's, clipped to ``v_max``). Parametrised by
   the slopes at zero rate and at ``v_max`` (``W_i(v) = W_0i (1 - v/v_max) + W_1i v/v_max``,
   eq. 17), the play part is linear in them, so the same refinement applies with the play
   regressors split in two; ``positive`` bounds both ends. It starts from the joint
   equation-error fit (eq. 10) and from the rate-independent joint fit with ``c = 0``; the
   better is kept, and if the rate-dependent model still scored worse in-sample than the
   rate-independent one, that one with ``c = 0`` is returned: the identification contains
   the rate-independent model.
4. Hysteresis plus an output lag (``output_lag="auto"``, :mod:`pihyst.rate._lag_fit`): the
   rate-independent joint fit on the outputs taken back through a first-order lag, ``tau`` by
   in-sample error (docs/output-lag.md).
5. Scores: each record's rms error in % of its output range (after its skip), for every
   candidate and for the slowest record's own fit; with ``validate``, every candidate fitted
   on all records but one and scored on that one. The returned model is the candidate of
   lowest mean leave-one-rate-out error (ties to the simpler), so the default is never worse
   out of sample than the rate-independent joint fit, which is a candidate.

Every sample of every record weighs the same in stages 2, 3 and 4.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np

from ..errors import DataError, PihystError
from ..identification import _solver as fs
from ..identification._auto import auto_skip, excitation_period
from ..identification._fit import DEFAULT_MAX_DELAY_S, DEFAULT_MAX_LAG
from ..model._creep import Creep
from ..model._delay import history_length
from ..model._modified import ModifiedPI, invert_saturation
from ..progress import Progress
from ..validate import is_number, sample_period
from . import _kernels as rate_kernels
from ._lag_fit import delagged, lag_grid, search_tau, with_lag
from ._model import RateDependentPI, check_v_max, record_rate
from ._result import RateComparison, RateFitResult
from ._stages import (
    _checked_structure,
    _lines_stage,
    _parse_records,
    _per_record_stage,
    _scan_rate_delay,
    _score_stage,
)

__all__ = ["MIN_VALIDATION_RECORDS", "PEAK_QUANTILE", "RateComparison", "fit_from_records"]

#: ``v_max`` defaults to the largest of the records' per-sample rates at this quantile (after
#: each record's skip): the rate of a constant-rate record, near the peak rate of a sinusoid,
#: and above the few spikes of a measured input's noise.
PEAK_QUANTILE = 0.99

#: Leave-one-rate-out needs at least this many records (two left to fit a rate dependence on).
MIN_VALIDATION_RECORDS = 3


@dataclass(frozen=True)
class _Rec:
    """One measured record, its skip (samples) and its rate (input units per second)."""

    x: np.ndarray
    z: np.ndarray
    name: str
    skip: int
    rate: float
    peak: float  # the 99th percentile of the per-sample rate after the skip (eq. 16)


# -- records ------------------------------------------------------------------------------------

def _as_records(records, rates, dt, skip) -> tuple[list[_Rec], float]:
    """Records as :class:`_Rec` with one shared sample period; Record-like objects (``x``, ``z``,
    ``dt``, optional ``name``, ``skip``) or the pairs and dicts :func:`fit_rate` takes."""
    if isinstance(records, Mapping) or not isinstance(records, Sequence) or not records:
        raise DataError("`records` must be a non-empty list of Records, (x, z) pairs or {'x', 'z'} dicts")
    if all(hasattr(r, "x") and hasattr(r, "z") and hasattr(r, "dt") for r in records):
        periods = {float(r.dt) for r in records}
        if len(periods) > 1 or (dt is not None and float(dt) not in periods):
            raise DataError(f"the records must share one sample period; got {sorted(periods)} s"
                            + (f" and dt={dt}" if dt is not None else "") + ": resample them first")
        dt = periods.pop()
        raw: Sequence[Any] = [(r.x, r.z) for r in records]
        names = [str(getattr(r, "name", "") or f"record {k}") for k, r in enumerate(records)]
        skips = [getattr(r, "skip", skip) for r in records]
    else:
        if dt is None:
            raise PihystError("give the sample period `dt` (s) with (x, z) records, or pass Records")
        raw, names, skips = records, [f"record {k}" for k in range(len(records))], [skip] * len(records)
    dt = sample_period(dt, error=PihystError)
    parsed = _parse_records(raw, rates, dt)
    if len(parsed) < 2:
        raise DataError(f"a rate dependence needs records at 2 or more rates; got {len(parsed)}")
    out = []
    for k, ((x, z, v), name, s) in enumerate(zip(parsed, names, skips, strict=True)):
        s = _skip_samples(s, x, k)
        if x.size - s < 8:
            raise DataError(f"{name}: {x.size - s} samples after the skip of {s}; too few to fit")
        v = record_rate(x, dt, skip=s) if v is None else float(v)
        if not (np.isfinite(v) and v >= 0):
            raise DataError(f"{name}: the rate must be a finite number >= 0; got {v}")
        peak = float(np.quantile(np.abs(np.diff(x[s:])), PEAK_QUANTILE)) / dt
        out.append(_Rec(x=x, z=z, name=name, skip=s, rate=v, peak=max(peak, v)))
    rates_arr = np.array([r.rate for r in out])
    if np.ptp(rates_arr) <= 0:
        raise DataError(f"the records must be at 2 or more different rates; got {rates_arr.tolist()}")
    return out, dt


def _skip_samples(s, x, k: int) -> int:
    if isinstance(s, str):
        if s.strip().lower() != "auto":
            raise PihystError(f'`skip` must be "auto" or a number of samples >= 0; got {s!r}')
        return auto_skip(x)
    if isinstance(s, bool) or not is_number(s) or int(s) != s or s < 0:
        raise PihystError(f'record {k}: `skip` must be "auto" or a non-negative number of samples; got {s!r}')
    return int(s)


# -- stages -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Options:
    delay: object
    lag: int
    max_delay: float | None
    positive: bool
    eps: float
    v_max: float | None
    n_play: int
    n_deadzone: int
    creep: object
    input_unit: str
    output_unit: str
    output_lag: bool = False


def _structure(recs: list[_Rec], idx: Sequence[int], dt: float,
               opts: _Options) -> tuple[ModifiedPI, str, ModifiedPI]:
    """Stage 1: :func:`pihyst.fit` on the slowest of the records ``idx`` (thresholds, saturation,
    offsets, initial state, delay and creep), an estimated delay estimated again on all of
    them, the name of that record, and the slowest record's own fit (before the joint delay)."""
    from ..identification import fit

    k = min(idx, key=lambda i: recs[i].rate)
    rec = recs[k]
    lag = opts.lag or None
    res = fit(rec.x, rec.z, n_play=opts.n_play, n_deadzone=opts.n_deadzone,
              mode="invertible" if opts.positive else "unconstrained",
              delay="auto" if lag is not None else opts.delay, lag=lag, max_delay=opts.max_delay,
              creep=opts.creep, skip=rec.skip, eps=opts.eps, dt=dt,
              input_unit=opts.input_unit, output_unit=opts.output_unit)
    base = alone = res.model
    hi = _joint_delay_bound(recs, idx, dt, base.r.size, opts.max_delay)
    if res.delay_method == "auto" and len(idx) > 1 and hi >= 1:
        d_inv, ws_inv = invert_saturation(base.d, base.ws)
        parsed = [(recs[i].x, recs[i].z, recs[i].rate) for i in idx]
        est = _scan_rate_delay(parsed, base.r, d_inv, ws_inv, base.x_offset, base.z_offset, dt,
                               max(recs[i].skip for i in idx), hi * dt, lambda f: None)
        base = base.replace(delay=est.samples * dt)
    return base, rec.name, alone


def _joint_delay_bound(recs, idx, dt: float, n: int, max_delay) -> int:
    """The top of the joint delay scan (samples): ``max_delay``, else 50 samples or 50 ms
    (whichever is longer) cut to a quarter of the shortest excitation period (as :func:`pihyst.fit`)
    and to what the shortest record leaves after the largest skip."""
    if max_delay is not None:
        hi = math.ceil(float(max_delay) / dt - 1e-9)
    else:
        hi = max(DEFAULT_MAX_LAG, math.ceil(DEFAULT_MAX_DELAY_S / dt))
        for i in idx:
            period = excitation_period(recs[i].x[recs[i].skip:], dt)
            if period is not None:
                hi = min(hi, max(1, math.floor(0.25 * period / dt)))
    room = min(recs[i].x.size for i in idx) - max(recs[i].skip for i in idx) - 2 * n - 1
    return min(hi, room)


@dataclass(frozen=True)
class _Rows:
    """The regressors of the records ``idx`` under one structure, stacked (rows: scored samples)."""

    H: np.ndarray  # play outputs (eq. 1-2) of the delayed input
    A: np.ndarray  # v / v_max per row (eq. 16, clipped)
    C: np.ndarray  # creep low-pass outputs
    z: np.ndarray
    gain: float


def _rows(base: ModifiedPI, recs: list[_Rec], idx: Sequence[int], top: float) -> _Rows:
    dt, D = base.dt, base.delay
    L = history_length(D, dt)
    taus = base.creep.tau if base.creep is not None else ()
    Hs, As, Cs, zs, gains = [], [], [], [], []
    for k in idx:
        rec = recs[k]
        b = fs.bank(rec.x, D, dt, base.x_offset, base.r, base.y0, taus)
        rows = slice(L + rec.skip, rec.x.size)
        if rows.stop - rows.start < 2 * base.r.size:
            raise DataError(f"{rec.name}: too few samples after the delay and the skip of {rec.skip}")
        v = rate_kernels.reference_rates(b.xd, np.nan, dt, top)
        Hs.append(b.H[rows])
        As.append(v[rows] / top)
        Cs.append(b.C[rows])
        zs.append(rec.z[rows])
        gains.append(float(np.ptp(rec.z[rows])) / max(float(np.ptp(b.xd[rows])), 1e-300))
    return _Rows(H=np.vstack(Hs), A=np.concatenate(As), C=np.vstack(Cs), z=np.concatenate(zs),
                 gain=float(np.mean(gains)))


def _split(H: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Play regressors whose cumulative slopes are ``[W(0), W(v_max)]`` (eq. 17 at both ends):
    the columns ``G = [Hd (1 - a), Hd a]`` summed from the right, so that the refinement's
    differencing of them gives ``G`` back."""
    Hd = fs.differenced(H)
    G = np.hstack([Hd * (1.0 - a)[:, None], Hd * a[:, None]])
    return np.cumsum(G[:, ::-1], axis=1)[:, ::-1]


def _refine(H, rows: _Rows, d, ws, w, wc, z_off, opts: _Options) -> fs.Refined:
    return fs.refine(H, rows.C, rows.z, d=d, ws=ws, w=w, wc=wc, z_offset=z_off,
                     lo_h=opts.eps * rows.gain, lo_s=opts.eps, bounded=opts.positive, free_offset=True)


def _creep_of(base: ModifiedPI):
    return (lambda w: Creep(tau=base.creep.tau, w=w)) if base.creep is not None else (lambda w: None)


def _joint_ri(base: ModifiedPI, rows: _Rows, opts: _Options) -> tuple[ModifiedPI, fs.Refined]:
    """Stage 2: the rate-independent joint fit on ``rows`` (the model and the solver's result)."""
    wc0 = base.creep.w if base.creep is not None else np.zeros(0)
    ri = _refine(rows.H, rows, base.d, base.ws, base.w, wc0, base.z_offset, opts)
    # dataclasses.replace, as ModifiedPI.replace does, keeps the type ModifiedPI for the checker;
    # one offset for all records (no groups): refine's z_offset is a float here.
    return replace(base, w=ri.w, ws=ri.ws, z_offset=float(ri.z_offset), creep=_creep_of(base)(ri.wc)), ri


def _joint(base: ModifiedPI, rows: _Rows, top: float,
           opts: _Options) -> tuple[ModifiedPI, RateDependentPI, bool]:
    """Stages 2 and 3: the rate-independent and the rate-dependent joint fits on ``rows``.

    Returns both models and whether ``c = 0`` was kept (the rate terms lowered nothing).
    """
    n = base.r.size
    ri_model, ri = _joint_ri(base, rows, opts)
    H2 = _split(rows.H, rows.A)
    W_ri = np.cumsum(ri.w)
    starts = [(base.d, ri.ws, fs.from_slopes(np.concatenate([W_ri, W_ri])), ri.wc, ri.z_offset)]
    d_inv = invert_saturation(base.d, base.ws)[0]
    w_lin, wc_lin, d_lin, ws_lin, z_lin, _ = fs.linear_stage(
        H2, rows.C, rows.z, d_inv, base.z_offset, opts.eps * rows.gain, opts.eps, opts.positive, True)
    if np.all(np.isfinite(w_lin)):
        starts.append((d_lin, ws_lin, w_lin, wc_lin, z_lin))
    d, sol = starts[0][0], _refine(H2, rows, *starts[0], opts)
    for start in starts[1:]:
        other = _refine(H2, rows, *start, opts)
        if other.cost < sol.cost:
            d, sol = start[0], other
    creep = _creep_of(base)
    W = np.cumsum(sol.w)
    W0, W1 = W[:n], W[n:]
    rd = RateDependentPI.from_rate_independent(
        replace(ri_model, w=fs.from_slopes(W0), d=d, ws=sol.ws, z_offset=float(sol.z_offset),
                creep=creep(sol.wc)),
        (W1 - W0) / top, v_max=top)
    c_zero = not sol.cost < ri.cost
    if c_zero:
        rd = RateDependentPI.from_rate_independent(ri_model, np.zeros(n), v_max=top)
    return ri_model, rd, c_zero


def _errors(model, rec: _Rec) -> tuple[float, float, float]:
    """rms error, output range and rms in % of it, after the delay and the record's skip."""
    L = history_length(model.delay, model.dt)
    e = (model(rec.x) - rec.z)[L + rec.skip:]
    span = float(np.ptp(rec.z[L + rec.skip:]))
    rms = float(np.sqrt(np.mean(e * e)))
    return rms, span, 100.0 * rms / span if span > 0 else math.inf


def _top(recs: list[_Rec], idx: Sequence[int], v_max) -> float:
    top = float(max(recs[k].peak for k in idx)) if v_max is None else check_v_max(v_max)
    if not (np.isfinite(top) and top > 0):
        raise PihystError(f"`v_max` must be a finite rate > 0 for a fitted model; got {top!r}")
    return top


def _fit_on(recs, idx, dt, opts: _Options, cache: dict):
    """Stages 1-3 on the records ``idx``: (rate-independent, rate-dependent, c = 0 kept, from)."""
    k = min(idx, key=lambda i: recs[i].rate)
    if k not in cache:
        cache[k] = _structure(recs, idx, dt, opts)
    base, name, _ = cache[k]
    top = _top(recs, idx, opts.v_max)
    ri, rd, c_zero = _joint(base, _rows(base, recs, idx, top), top, opts)
    return ri, rd, c_zero, name


def _sse(model, recs: list[_Rec], idx: Sequence[int]) -> float:
    """Summed squared output error of ``model`` over the records ``idx`` (after delay and skip)."""
    L = history_length(model.delay, model.dt)
    total = 0.0
    for i in idx:
        e = (model(recs[i].x) - recs[i].z)[L + recs[i].skip:]
        total += float(e @ e)
    return total


def _fit_lag_on(recs, idx, dt, opts: _Options, ri: ModifiedPI) -> ModifiedPI:
    """Hysteresis plus an output lag on the records ``idx`` (:mod:`pihyst.rate._lag_fit`): the
    rate-independent joint fit on the de-lagged outputs for each candidate ``tau``, the ``tau`` of
    least in-sample error; ``ri`` (the fit without a lag) when no lag lowers that error."""
    def evaluate(tau: float):
        lr = delagged(recs, tau, dt)
        base, _, _ = _structure(lr, idx, dt, opts)
        top = _top(lr, idx, opts.v_max)
        model = with_lag(_joint_ri(base, _rows(base, lr, idx, top), opts)[0], tau)
        return _sse(model, recs, idx), model

    _, cost, model = search_tau(evaluate, lag_grid([recs[i].x[recs[i].skip:] for i in idx], dt))
    return cast(ModifiedPI, model) if cost < _sse(ri, recs, idx) else ri


def _validation(recs, dt, opts: _Options, cache: dict,
                sub) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Stage 4's leave-one-rate-out: every candidate fitted without record ``k`` (the lag's ``tau``
    chosen again on the others), scored on it."""
    ri_pct, rd_pct, lag_pct = [], [], []
    everyone = range(len(recs))
    for k in everyone:
        others = [i for i in everyone if i != k]
        ri, rd, _, _ = _fit_on(recs, others, dt, opts, cache)
        ri_pct.append(_errors(ri, recs[k])[2])
        rd_pct.append(_errors(rd, recs[k])[2])
        if opts.output_lag:
            lag_pct.append(_errors(_fit_lag_on(recs, others, dt, opts, ri), recs[k])[2])
        sub((k + 1) / len(recs))
    return np.array(ri_pct), np.array(rd_pct), (np.array(lag_pct) if opts.output_lag else None)


#: The candidates in order of simplicity: a tie in the leave-one-rate-out score goes to the first.
CANDIDATES = ("rate-independent", "hysteresis + lag", "rate-dependent")


def _choose(loro: dict) -> tuple[str, str]:
    """The candidate of lowest mean leave-one-rate-out error, and why (``loro``: name -> errors)."""
    means = {k: float(np.mean(v)) for k, v in loro.items() if v is not None}
    best = min((k for k in CANDIDATES if k in means), key=lambda k: means[k])
    others = ", ".join(f"{k} {means[k]:.3g} %" for k in CANDIDATES if k in means and k != best)
    return best, (f"{best}: lowest mean leave-one-rate-out error, {means[best]:.3g} % (against "
                  f"{others})")


def fit_from_records(records, *, rates=None, dt=None, delay="auto", lag=0, max_delay=None, skip="auto",
                     positive=True, eps=1e-3, v_max=None, method="output", n_play=10, n_deadzone=4,
                     creep="auto", validate=True, input_unit=None, output_unit=None, output_lag="auto",
                     progress=None):
    """:func:`pihyst.rate.fit_rate` without a base model: the stages of this module.

    Returns a :class:`pihyst.rate.RateFitResult` whose ``comparison`` holds the per-record
    errors of every candidate (:class:`RateComparison`): the rate-independent and rate-dependent
    joint fits, hysteresis plus an output lag (``output_lag="auto"``, :mod:`pihyst.rate._lag_fit`)
    and the slowest record's own fit. The returned model is the candidate of lowest mean
    leave-one-rate-out error (the rate-dependent one without validation); its per-rate slopes and
    lines (Fig. 11) are those of the records under the structure of stage 1.
    """
    if method != "output":
        raise PihystError(f'without `base` or `r` the method is "output" (the joint output-error fit); '
                          f'got {method!r}: give `base` or `r` for "lines" or "joint"')
    if isinstance(lag, bool) or not is_number(lag) or int(lag) != lag or lag < 0:
        raise PihystError(f"`lag` must be a non-negative number of samples; got {lag!r}")
    if not (is_number(eps) and eps > 0):
        raise PihystError(f"`eps` must be a positive number; got {eps}")
    if output_lag not in ("auto", "none", None):
        raise PihystError(f'`output_lag` must be "auto" (identify a lag and keep it when leave-one-rate-out '
                          f'says so) or "none"; got {output_lag!r}')
    prog = Progress(progress)
    recs, dt = _as_records(records, rates, dt, skip)
    opts = _Options(delay=delay, lag=int(lag), max_delay=max_delay, positive=bool(positive), eps=float(eps),
                    v_max=v_max, n_play=n_play, n_deadzone=n_deadzone, creep=creep,
                    input_unit=input_unit or "um", output_unit=output_unit or "um",
                    output_lag=output_lag == "auto")
    cache: dict = {}
    everyone = list(range(len(recs)))
    with prog.stage("structure and joint fits", 0.2):
        ri, rd, c_zero, name = _fit_on(recs, everyone, dt, opts, cache)
    lag_model = None
    if opts.output_lag:
        with prog.stage("output lag", 0.2):
            lag_model = _fit_lag_on(recs, everyone, dt, opts, ri)
    loro, note = (None, None, None), ""
    if not validate:
        note = "validate=False"
    elif len(recs) < MIN_VALIDATION_RECORDS:
        note = f"leave-one-rate-out needs {MIN_VALIDATION_RECORDS} or more records; got {len(recs)}"
    else:
        with prog.stage("leave-one-rate-out", 0.55) as sub:
            loro = _validation(recs, dt, opts, cache, sub)
    if loro[0] is None:
        chosen, why = "rate-dependent", f"rate-dependent: not validated ({note}); never worse in-sample"
    else:
        chosen, why = _choose(dict(zip(CANDIDATES, (loro[0], loro[2], loro[1]), strict=True)))
    zeros = np.zeros(rd.n_play)
    model = {"rate-dependent": rd,
             "rate-independent": RateDependentPI.from_rate_independent(ri, zeros, v_max=rd.v_max),
             "hysteresis + lag": None if lag_model is None else
             RateDependentPI.from_rate_independent(lag_model, zeros, v_max=rd.v_max)}[chosen]
    assert model is not None  # "hysteresis + lag" is chosen only when it was fitted
    alone = cache[min(everyone, key=lambda i: recs[i].rate)][2]
    ri_err = [_errors(ri, r) for r in recs]
    rd_err = [_errors(rd, r) for r in recs]
    comparison = RateComparison(
        names=tuple(r.name for r in recs), rates=np.array([r.rate for r in recs]),
        skips=tuple(r.skip for r in recs), output_range=np.array([e[1] for e in rd_err]),
        ri_pct=np.array([e[2] for e in ri_err]), rd_pct=np.array([e[2] for e in rd_err]),
        rate_independent=ri, c_zero=c_zero, structure_from=name,
        loro_ri_pct=loro[0], loro_rd_pct=loro[1], validation_note=note,
        lag_pct=None if lag_model is None else np.array([_errors(lag_model, r)[2] for r in recs]),
        loro_lag_pct=loro[2], lag_model=lag_model,
        alone_pct=np.array([_errors(alone, r)[2] for r in recs]), chosen=chosen, choice=why,
    )
    # Fig. 11: per-record slopes and their lines under the joint structure.
    st = _checked_structure(rd.r, rd.d, rd.ws, dt, rd.x_offset, rd.z_offset, rd.y0, rd.input_unit,
                            rd.output_unit)
    parsed = [(r.x, r.z, r.rate) for r in recs]
    per = _per_record_stage(parsed, st, rd.delay, [r.skip for r in recs])
    lines = _lines_stage(per, rd.v_max, opts.positive, opts.eps)
    record_rmse, _ = _score_stage(rd, per, st, rd.delay)
    prog.done()
    return RateFitResult(
        model=model, rates=lines.rates, slopes_per_rate=lines.S, intercepts=lines.intercepts,
        coefficients=lines.coefs, r_squared=lines.r2, record_rmse=record_rmse,
        line_rmse=np.array([_errors(model, r)[0] for r in recs]), positive=opts.positive,
        lag=round(model.delay / dt), skip=min(r.skip for r in recs), method="output", delay=model.delay,
        delay_method="given" if (is_number(delay) or lag) else "auto", comparison=comparison,
    )
