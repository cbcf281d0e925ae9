"""Identification of the modified PI model from measured records (chapter section 3.3, eq. 10).

With the thresholds fixed, the equation error
``E = w_h^T H_r[x_D] + w_c^T c[x_D] - w_s'^T S_d'[z]`` is linear in the play weights, the creep
weights and the *inverse* saturation weights, so a linear least-squares problem gives a first
model; the inverse saturation is then turned into the forward one by eq. 13 (the map is its own
inverse). Parametrising by cumulative slopes instead of weights turns "invertible" into simple
bounds. A nonlinear refinement (analytic Jacobian, :mod:`pihyst.identification._solver`) then
minimises the output error of eq. 9 itself. ``x_D`` is the input delayed by the loop delay,
estimated by a coarse-to-fine scan of the linear stage (:mod:`pihyst.identification._delay`);
the start-up skip and the creep operators are chosen by the rules of
:mod:`pihyst.identification._auto` (docs/delay-and-creep.md, docs/identification.md).

:func:`fit` is a short composition of stages, each a function below: checks, thresholds, the
excitation period and creep candidates, the delay, the creep time constant, the linear stage
(with the initial play states), the refinement and the result. Several records are identified
jointly (:mod:`pihyst.identification._problem`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..errors import DataError, PihystError
from ..model._creep import Creep
from ..model._modified import ModifiedPI
from ..model._operators import thresholds_importance, thresholds_uniform
from ..progress import Progress
from ..validate import is_number
from . import _solver as fs
from ._alignment import AUTO
from ._auto import creep_plan, excitation_period
from ._delay import check_fit_delay, delay_bound
from ._options import Options, parse
from ._problem import Linear, Part, Problem
from ._record import Record, check_arrays
from ._result import FitResult, RecordFit
from ._rules import MIN_TRAIN_PERIODS, NEAR_PERIODS, FitWarning, beyond_warning, skip_rule
from ._validation import score

__all__ = ["FitResult", "fit"]

#: Default largest delay tried by ``delay="auto"``: 50 samples or 50 ms, whichever is longer,
#: but at most a quarter of the excitation period (a delay of a whole period is invisible in a
#: periodic record).
DEFAULT_MAX_LAG = 50
DEFAULT_MAX_DELAY_S = 0.05
DEFAULT_DT = 1e-3


def _max_delay_samples(max_lag, max_delay, dt: float, period: float | None, n: int) -> int:
    """The top of the delay scan in samples; a given bound beyond :func:`delay_bound` is refused,
    the default is cut to it."""
    if max_delay is not None:
        if not (is_number(max_delay) and max_delay >= 0):
            raise PihystError(f"`max_delay` must be a number of seconds >= 0; got {max_delay!r}")
        if max_lag is not None:
            raise PihystError("give `max_delay` (seconds) or `max_lag` (samples), not both")
        check_fit_delay(float(max_delay), dt, n, name="max_delay")
        return math.ceil(max_delay / dt - 1e-9)
    if max_lag is not None:
        if isinstance(max_lag, bool) or not is_number(max_lag) or int(max_lag) != max_lag or max_lag < 0:
            raise PihystError(f"`max_lag` must be a whole number of samples >= 0; got {max_lag!r}")
        check_fit_delay(int(max_lag) * dt, dt, n, name="max_lag * dt")
        return int(max_lag)
    hi = max(DEFAULT_MAX_LAG, math.ceil(DEFAULT_MAX_DELAY_S / dt))
    if period is not None:
        hi = min(hi, max(1, math.floor(0.25 * period / dt)))
    return max(0, min(hi, math.floor(delay_bound(dt, n) / dt + 1e-9)))


def _as_records(x, z, dt, skip) -> list[Record]:
    """The records of a call: ``fit(x, z, dt=..., skip=...)`` or ``fit([Record, ...])``."""
    if z is not None:
        x, z = check_arrays(x, z)
        return [Record(x=x, z=z, dt=DEFAULT_DT if dt is None else dt, skip=skip)]
    if isinstance(x, Record):
        x = [x]
    if not (isinstance(x, Sequence) and x and all(isinstance(r, Record) for r in x)):
        raise PihystError("give the input and output arrays, fit(x, z, dt=...), or a list of "
                          "pihyst.identification.Record objects, fit([rec_a, rec_b, ...])")
    if not (isinstance(skip, str) and skip == AUTO):
        raise PihystError("with Record objects, give each record its own skip (Record(..., skip=...)); "
                          f"got skip={skip!r} for the call")
    rdt = x[0].dt
    if dt is not None and not math.isclose(dt, rdt, rel_tol=1e-9):
        raise PihystError(f"`dt` = {dt!r} s disagrees with the records' sample period {rdt!r} s; "
                          "leave it out")
    for r in x[1:]:
        if not math.isclose(r.dt, rdt, rel_tol=1e-6):
            raise DataError(f"all records of one fit need the same sample period; record {r.name!r} has "
                            f"{r.dt:g} s, the first {rdt:g} s: resample it")
    return list(x)


@fs.single_thread_blas
def fit(
    x,
    z=None,
    *,
    n_play: int = 10,
    n_deadzone: int = 4,
    mode: str = "invertible",
    spacing: str = "uniform",
    r=None,
    d=None,
    delay: float | str | None = "auto",
    lag: int | str | None = None,
    max_lag: int | None = None,
    max_delay: float | None = None,
    creep="auto",
    period: float | None = None,
    skip: int | str = "auto",
    train_fraction: float = 1.0,
    train_samples: int | None = None,
    refine: bool = True,
    x_offset: float | str = "auto",
    z_offset: float | str = "auto",
    y0: str = "auto",
    eps: float = 1e-3,
    dt: float | None = None,
    input_unit: str = "um",
    output_unit: str = "um",
    offsets: str = "shared",
    validate=(),
    validation_tare: tuple[float, float] | None = None,
    progress=None,
) -> FitResult:
    """Identify a modified PI model, its loop delay and its creep from one or several records.

    Parameters
    ----------
    x, z : measured input and output, same length, sampled every ``dt`` seconds (default
        1 ms); or ``x`` a list of :class:`pihyst.identification.Record` (and no ``z``): one model
        identified jointly from all of them, each with its own skip and initial play states,
        shared thresholds over the union of their fitted input ranges, one delay and one creep
        (docs/identification.md). Records carry their own ``dt`` and ``skip``.
    n_play, n_deadzone : number of play (``n + 1``) and dead-zone (``m + 1``) operators;
        ``n_deadzone = 1`` is the classical PI model.
    mode : ``"invertible"`` bounds every cumulative slope below by ``eps`` times the record's
        mean gain, so eq. 13 is exact; ``"unconstrained"`` may return non-positive slopes.
    spacing : play thresholds ``"uniform"`` or ``"importance"``; or pass ``r`` (and ``d``,
        dead-zone thresholds in output units above the output minimum) explicitly.
    delay : the loop delay in seconds (fractional), ``None`` for none, or ``"auto"``: the delay
        minimising the training residual of the linear stage (eq. 10), found by a coarse grid of
        whole samples, halving steps and a bounded Brent search to 0.01 sample over
        ``[0, max_delay]``; the regressors are computed once per candidate and only the winner
        is refined. Its standard uncertainty comes from the curvature of the residual sum of
        squares at the minimum, ``s^2 / a`` with ``RSS ~ RSS_0 + a (q - q_0)^2``, inflated by
        ``(1 + rho) / (1 - rho)`` for the lag-one autocorrelation ``rho`` of the residual (the
        effective sample size of correlated residuals); see :mod:`pihyst.identification`.
    lag : alias of ``delay`` in whole samples (``delay = lag * dt``; ``lag="auto"`` is
        ``delay="auto"``).
    max_lag, max_delay : the largest delay tried by ``"auto"``, in samples or seconds (default:
        50 samples or 50 ms, whichever is longer, at most a quarter of the excitation period).
    creep : time constants (s) of creep operators (first-order low-passes of the delayed input
        whose weights are solved with the play weights and kept in the refinement), ``None``
        for none, or ``"auto"``: one creep operator when the training window spans at least 10
        excitation periods (the period of the input's strongest spectral line), with its time
        constant from a log grid (8 per octave) between 5 periods (below, it would act as a
        phase term) and the time from the record's start to the end of training, chosen by the
        training residual of eq. 10 (never by the hold-out): the longest whose residual sum of
        squares is within 5 % of the smallest (logarithmic creep has no time scale of its own
        and the residual hardly separates such constants, while the short ones stop predicting
        the drift), refined by a bounded Brent search when it is the smallest itself (a creep
        with a time constant of its own); :func:`pihyst.identification._auto.creep_plan`. The
        rule used is ``FitResult.creep_rule``.
    period : the excitation period (s) these two rules use; default ``None``: the period of the
        input's strongest spectral line after the skip
        (:func:`pihyst.identification.excitation_period`). Give it for a record that joins
        several kinds of excitation (a major loop, inner loops, a sweep), where no single line
        holds a quarter of the variance and the rules would otherwise find no period.
    skip : samples of start-up transient left out of the fit (the model still runs over them),
        or ``"auto"``: until the input has reached both its minimum and its maximum once
        (within 2 % of its range), after which the loop no longer depends on the power-up
        state. The rule used is ``FitResult.skip_rule``.
    train_fraction, train_samples : the training window after ``skip`` (fraction of the rest,
        or a number of samples); what follows it is the hold-out.
    refine : follow the linear solution with a nonlinear least-squares fit of eq. 9's output
        error (analytic Jacobian; also started from the classical PI, so the modified model is
        never worse than the classical one on the training window).
    x_offset : input offset; ``"auto"`` uses the input minimum when the input goes negative
        (a bipolar actuator), else 0 (a one-sided actuator starting de-energised).
    z_offset : output offset the dead-zone thresholds ``d`` are measured from in the linear
        stage; ``"auto"`` starts from the training output's minimum and lets the fit move it.
        A number fixes it.
    y0 : the play states at the record's first sample. ``"zero"`` is the chapter's usual
        ``y0 = 0`` (eq. 2): an actuator that was never driven. ``"loop-bottom"`` is ``y0_i = r_i``,
        where every play sits after a descent to the input offset. ``"auto"`` keeps whichever
        describes the record from its first sample to the end of training better.
    offsets : with several records, ``"shared"`` (one output offset) or ``"per-record"``: each
        record its own fitted output offset (a sensor re-zeroed between sessions); the model
        keeps the first record's, ``FitResult.records`` has each.
    validate : records (:class:`pihyst.identification.Record`) the model is scored on after the
        fit (``FitResult.validation``, each score equal to ``pihyst apply`` on that record). With
        them, ``n_play="auto"`` tries each of ``N_PLAY_CANDIDATES`` and keeps the count with the
        smallest mean validation rmse (never chosen on the hold-out).
    validation_tare : ``(t0, t1)`` s: re-zero each validation record on ``[t0, t1)`` and score from
        ``t1`` on, as ``pihyst apply --tare`` (``validation_raw``: untared; docs/identification.md).
    progress : ``progress(fraction, stage)`` called as the fit proceeds (:mod:`pihyst.progress`).

    Returns
    -------
    FitResult
    """
    records = _as_records(x, z, dt, skip)
    tare = _validation_tare(validation_tare, validate := _as_validation(validate, records[0].dt))
    kw = dict(n_deadzone=n_deadzone, mode=mode, spacing=spacing, r=r, d=d, delay=delay,
              lag=lag, max_lag=max_lag, max_delay=max_delay, creep=creep, period=period,
              train_fraction=train_fraction, train_samples=train_samples, refine=refine,
              x_offset=x_offset, z_offset=z_offset, y0=y0, eps=eps, dt=records[0].dt,
              input_unit=input_unit, output_unit=output_unit, offsets=offsets)
    if isinstance(n_play, str) and n_play.strip().lower() == AUTO:
        return _choose_n_play(records, validate, kw, progress, tare)
    return identify(records, parse(n_play=n_play, **kw), progress, validate, tare)


def _validation_tare(window, validate):
    """``validation_tare`` checked: ``(t0, t1)`` seconds, or ``None`` without one."""
    if window is None:
        return None
    if not validate:
        raise PihystError("`validation_tare` re-zeroes the validation records; give them (validate=[...], "
                          "CLI --validate FILE)")
    try:
        t0, t1 = (float(v) for v in window)
    except (TypeError, ValueError):
        raise PihystError(f"`validation_tare` must be (t0, t1) in seconds; got {window!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
        raise PihystError(f"`validation_tare` must be (t0, t1) seconds with 0 <= t0 < t1; got {window!r}")
    return (t0, t1)


#: The play operator counts ``n_play="auto"`` tries on the validation records.
N_PLAY_CANDIDATES = (5, 10, 15, 20, 25)


def _as_validation(validate, dt: float) -> list[Record]:
    if isinstance(validate, Record):
        validate = [validate]
    validate = list(validate or ())
    for v in validate:
        if not isinstance(v, Record):
            raise PihystError(f"`validate` must be a list of Record objects; got {type(v).__name__}")
        if not math.isclose(v.dt, dt, rel_tol=1e-6):
            raise DataError(f"validation record {v.name!r} has a sample period of {v.dt:g} s, the fit "
                            f"{dt:g} s: the model runs at one sample period; resample it")
    return validate


def _choose_n_play(records, validate, kw, progress, tare=None) -> FitResult:
    """``n_play="auto"``: every candidate fitted, the smallest mean validation rmse kept."""
    if not validate:
        raise PihystError('n_play="auto" chooses the operator count on validation records; give them '
                          "(validate=[...], CLI --validate FILE): the in-record hold-out cannot choose it")
    prog = Progress(progress)
    found = []
    for i, n in enumerate(N_PLAY_CANDIDATES):
        with prog.stage(f"n_play {n}", 1.0 / len(N_PLAY_CANDIDATES)) as sub:
            res = identify(records, parse(n_play=n, **kw), lambda f, _stage, sub=sub: sub(f), validate, tare)
        found.append((float(np.mean([sc.rmse for sc in res.validation])), i, res))
    best = min(found, key=lambda f: (f[0], f[1]))[2]
    prog.done()
    return dataclasses.replace(best, n_play_scores=tuple((N_PLAY_CANDIDATES[i], v) for v, i, _ in found))


def identify(records: list[Record], opts: Options, progress=None, validate=(), tare=None) -> FitResult:
    """The stages of :func:`fit` on checked records and options; ``validate`` records are scored
    (re-zeroed first on the window ``tare``, ``(t0, t1)`` seconds, if given)."""
    prog = Progress(progress)
    warns: list[FitWarning] = []
    parts, x_off = _check_parts(records, opts, warns)
    r, states = _thresholds(parts, opts, x_off)
    pb = Problem(parts, r, opts, x_off)
    period = _period(parts, opts, x_off)
    candidates, creep_rule = _creep_candidates(pb, opts, period)
    D, est = _delay_stage(pb, opts, states, candidates, period, prog, warns)
    taus = tuple(candidates)
    if opts.creep.auto and len(candidates) > 1:
        rows, xrows = pb.rows(D), [tr for tr, _ in pb.windows(D)]
        with prog.stage("creep time constant", 0.1) as sub:
            taus = (pb.choose_tau(D, [states[0]] * len(parts), rows, xrows, candidates, sub),)
    with prog.stage("linear stage", 0.1):
        chosen, banks, lin = _linear_stage(pb, D, states, taus)
        if opts.creep.auto and taus:
            refused = _creep_artefact(taus[0], float(lin.wc[0]), period)
            if refused:
                warns.append(FitWarning("creep-refused", refused))
                creep_rule, taus = f"off: refused, {refused}", ()
                chosen, banks, lin = _linear_stage(pb, D, states, taus)
    sol = None
    if opts.solver.refine:
        with prog.stage("refinement", 1.0 - prog.fraction):
            sol = pb.refine(banks, pb.rows(D), [tr for tr, _ in pb.windows(D)], lin)
    res = _result(pb, opts, D, est, taus, creep_rule, chosen, banks, lin, sol)
    res = _checked(res, pb, opts, period, warns, validate, tare)
    prog.done()
    return res


def _creep_artefact(tau: float, weight: float, period: float | None) -> str:
    """Why an automatic creep operator is an artefact ('' if it is not)."""
    why = []
    if weight < 0:
        why.append(f"its weight {weight:.4g} is negative (creep adds to the output)")
    if period is not None and tau < NEAR_PERIODS * period:
        why.append(f"its time constant {tau:.4g} s is only {tau / period:.3g} excitation periods "
                   f"(< {NEAR_PERIODS}): a phase term of the loop, not creep")
    if not why:
        return ""
    return "auto creep picked tau " + f"{tau:.4g} s, but " + " and ".join(why) + "; fitted without creep"


def _checked(res: FitResult, pb: Problem, opts: Options, period, warns: list, validate,
             tare=None) -> FitResult:
    """The rules that check a finished fit, and the scores of the validation records."""
    lo, hi = res.train_input_range
    if res.creep is not None and not opts.creep.auto and np.any(res.creep.w < 0):
        warns.append(FitWarning("creep-negative", "a given creep time constant got a negative weight ("
                                + ", ".join(f"tau {t:.4g} s: {w:.4g}" for t, w in
                                            zip(res.creep.tau, res.creep.w, strict=True) if w < 0)
                                + "): it acts against the drift it should describe"))
    span = (res.train.stop - res.train.start) * opts.dt
    if period is None:
        if opts.delay.auto or opts.creep.auto:
            warns.append(FitWarning("no-period", "the input has no clear excitation period: creep is off, "
                                    "the delay range is the default one and the training window's "
                                    "length in periods cannot be checked; give --period (period=) for "
                                    "a record of mixed kinds"))
    elif span < MIN_TRAIN_PERIODS * period:
        warns.append(FitWarning("few-periods", f"the training window spans {span / period:.3g} excitation "
                                f"periods ({span:.4g} s, period {period:.4g} s; < {MIN_TRAIN_PERIODS}): "
                                "the loop is seen too few times to tell hysteresis from noise and drift"))
    for p, rf in zip(pb.parts, res.records or [res], strict=True):
        if rf.holdout.stop > rf.holdout.start:
            w = beyond_warning("holdout-beyond-range", "hold-out" + (f" of {p.name}" if res.records else ""),
                               p.x[rf.holdout], lo, hi)
            warns += [w] if w else []
    raw = tuple(score(res.model, rec, train_range=(lo, hi)) for rec in validate)
    for s in raw:
        warns.extend(s.warnings)
    if tare is None:
        return dataclasses.replace(res, warnings=tuple(warns), validation=raw)
    tared = tuple(score(res.model, rec, train_range=(lo, hi), tare_window=tare) for rec in validate)
    return dataclasses.replace(res, warnings=tuple(warns), validation=tared, validation_raw=raw)


def _check_parts(records: list[Record], opts: Options, warns: list) -> tuple[list[Part], float]:
    """Each record's skip (its own bounded rule), the checks against the record, the input offset."""
    n_min = min(rec.n for rec in records)
    if not opts.delay.auto:
        check_fit_delay(opts.delay.delay, opts.dt, n_min, name=opts.delay.given_as)
    parts = []
    for rec in records:
        if isinstance(rec.skip, int):  # Record checked it: a number of samples or "auto"
            skip, rule = rec.skip, "given"
        else:
            skip, rule, w = skip_rule(rec.x, rec.dt)
            if w is not None:
                warns.append(FitWarning(w.code, w.message + (f" (record {rec.name!r})" if len(records) > 1
                                                              else "")))
        ts = opts.window.train_samples
        # Against the record, once: a candidate delay shortens the aligned record by a few
        # samples, and the window is then cut to fit it, as before.
        if ts is not None and ts > rec.n - skip:
            raise DataError(
                f"the training window of {ts} samples is longer than the {rec.n - skip} samples "
                f"after the skip{_of(rec, records)}: no hold-out would be left. Shorten it, or "
                "train on everything (`--train-fraction 1`, the default; `train_fraction=1` in Python)"
            )
        parts.append(Part(x=rec.x, z=rec.z, skip=int(skip), skip_rule=rule, name=rec.name))
    x_offset = opts.offsets.x_offset
    x_off = float(min(min(p.x.min() for p in parts), 0.0)) if x_offset == AUTO else float(x_offset)
    return parts, x_off


def _of(rec: Record, records: list[Record]) -> str:
    return f" of record {rec.name!r}" if len(records) > 1 else ""


def _thresholds(parts: list[Part], opts: Options, x_off: float):
    """Play thresholds over the union of the fitted input ranges, and the initial states to try."""
    ops = opts.operators
    xs = []
    for p in parts:
        xk = p.x[p.skip :] - x_off
        if xk.size < 4 * (ops.n_play + ops.n_deadzone):
            where = f" of record {p.name!r}" if len(parts) > 1 else ""
            raise DataError(
                f"only {xk.size} samples after skipping {p.skip}{where}; need at least "
                f"{4 * (ops.n_play + ops.n_deadzone)} for {ops.n_play} play and {ops.n_deadzone} "
                "dead-zone operators"
            )
        xs.append(xk)
    x_span = float(np.ptp(xs[0] if len(xs) == 1 else np.concatenate(xs)))
    if x_span <= 0:
        raise DataError("the input is constant after the skipped samples; it must move to fit hysteresis")
    r = ops.r
    if r is None:
        r = (thresholds_uniform if ops.spacing == "uniform" else thresholds_importance)(x_span, ops.n_play)
    r = np.asarray(r, dtype=float)
    y0 = opts.offsets.y0
    if isinstance(y0, str):
        states = {"zero": [np.zeros(r.size)], "loop-bottom": [r.copy()]}.get(y0, [np.zeros(r.size), r.copy()])
    else:
        states = [np.asarray(y0, dtype=float)]
    return r, states


def _period(parts: list[Part], opts: Options, x_off: float) -> float | None:
    """The excitation period: given, or the strongest spectral line after the skip of the first
    record that has one."""
    if opts.creep.period is not None or not (opts.delay.auto or opts.creep.auto):
        return opts.creep.period
    for p in parts:
        found = excitation_period(p.x[p.skip :] - x_off, opts.dt)
        if found is not None:
            return found
    return None


def _creep_candidates(pb: Problem, opts: Options, period):
    """The creep time constants to try, and the rule (the training window without delay)."""
    if not opts.creep.auto:
        taus = opts.creep.taus
        return taus, ("given" if taus else "off")
    spans = [(tr.stop - tr.start, tr.stop) for tr, _ in pb.windows(0.0)]
    span, end = max(s for s, _ in spans), max(e for _, e in spans)
    plan = creep_plan(period, span * opts.dt, end * opts.dt)
    return plan.taus, plan.reason


def _delay_stage(pb: Problem, opts: Options, states, candidates, period, prog, warns: list):
    """The delay: given, or the scan of the linear stage's residual (``est`` its estimate)."""
    n_min = min(p.x.size for p in pb.parts)
    dl = opts.delay
    if not dl.auto:
        if dl.max_lag is not None or dl.max_delay is not None:
            _max_delay_samples(dl.max_lag, dl.max_delay, opts.dt, None, n_min)  # validated, not used
        return dl.delay, None
    hi = _max_delay_samples(dl.max_lag, dl.max_delay, opts.dt, period, n_min)
    with prog.stage("delay scan", 0.7) as sub:
        est = pb.scan([states[0]] * len(pb.parts), candidates[-1:] if opts.creep.auto else candidates,
                      hi, sub)
    q = est.samples
    D = round(q) * opts.dt if abs(q - round(q)) < 1e-9 else q * opts.dt
    if hi > 0 and q >= hi - 0.5:
        warns.append(FitWarning("delay-at-bound", f"the estimated delay {D * 1e3:.4g} ms ({q:.3g} samples) "
                                f"is at the top of its search range, {hi * opts.dt * 1e3:.4g} ms ({hi} "
                                "samples): the true delay may be longer, or the record cannot tell it; give "
                                "--max-delay (max_delay=) or the delay itself"))
    return D, est


def _linear_stage(pb: Problem, D: float, states, taus):
    """Eq. 10 at the chosen delay for each initial state; each record keeps the better start-up
    (its output error from its first sample to the end of its training window)."""
    rows = pb.rows(D)
    xrows = [tr for tr, _ in pb.windows(D)]
    L = pb.lag_of(D)
    tried = []
    for s0 in states:
        banks = pb.banks(D, [s0] * len(pb.parts), taus)
        lin = pb.linear(banks, rows, xrows)
        scores = []
        for k, (p, b, rw) in enumerate(zip(pb.parts, banks, rows, strict=True)):
            full = fs.predict(b.H, b.C, lin.w, lin.wc, lin.d, lin.ws, lin.offsets[k])
            early = full[L : rw.stop] - p.z[L : rw.stop]
            scores.append(float(np.mean(early**2)))
        tried.append((scores, banks, lin))
    picks = [min(range(len(states)), key=lambda i, k=k: tried[i][0][k]) for k in range(len(pb.parts))]
    if len(set(picks)) == 1:
        _, banks, lin = tried[picks[0]]
        return [states[picks[0]]] * len(pb.parts), banks, lin
    chosen = [states[i] for i in picks]
    banks = [tried[i][1][k] for k, i in enumerate(picks)]
    return chosen, banks, pb.linear(banks, rows, xrows)


def _result(pb: Problem, opts: Options, D: float, est, taus, creep_rule, chosen, banks, lin: Linear,
            sol) -> FitResult:
    """The model (the first record's initial states and offset) and the scores of every record."""
    w, wc, ws, offsets = lin.w, lin.wc, lin.ws, lin.offsets
    if sol is not None:
        w, wc, ws = sol.w, sol.wc, sol.ws
        offsets = tuple(float(v) for v in np.atleast_1d(sol.z_offset)) * (
            1 if np.ndim(sol.z_offset) else len(pb.parts))
    creep_obj = Creep(tau=list(taus), w=wc) if taus else None
    model = ModifiedPI(r=pb.r, w=w, y0=chosen[0], d=lin.d, ws=ws, dt=opts.dt, x_offset=pb.x_off,
                       z_offset=offsets[0], input_unit=opts.input_unit, output_unit=opts.output_unit,
                       delay=float(D), creep=creep_obj)
    L = pb.lag_of(D)
    per = []
    for k, (p, (train, holdout)) in enumerate(zip(pb.parts, pb.windows(D), strict=True)):
        mk = model if k == 0 else model.replace(y0=chosen[k], z_offset=offsets[k])
        per.append(RecordFit.score(p.name, mk, p.x, p.z, L, train, holdout, p.skip, p.skip_rule,
                                   banks[k].xd[L:]))
    first = per[0]
    xt = np.concatenate([p.x[tr] for p, (tr, _) in zip(pb.parts, pb.windows(D), strict=True)])
    return FitResult(
        model=model, mode=opts.solver.mode, lag=round(D / opts.dt), skip=first.skip, train=first.train,
        holdout=first.holdout, output_range=first.output_range, train_rmse=first.train_rmse,
        train_max_error=first.train_max_error, holdout_rmse=first.holdout_rmse,
        holdout_max_error=first.holdout_max_error, refined=opts.solver.refine,
        x=first.x, measured=first.measured, fitted=first.fitted,
        delay=float(D), delay_uncertainty=math.nan if est is None else est.uncertainty * opts.dt,
        delay_method="given" if est is None else "auto",
        delay_evaluations=0 if est is None else est.evaluations,
        creep=creep_obj, creep_rule=creep_rule, skip_rule=first.skip_rule,
        solver_status=None if sol is None else sol.status,
        solver_message="not refined" if sol is None else sol.message,
        solver_evaluations=0 if sol is None else sol.nfev,
        records=tuple(per) if len(per) > 1 else (),
        train_input_range=(float(xt.min()), float(xt.max())),
    )
