"""Identification of the modified PI model from measured records (chapter section 3.3, eq. 10).

With the thresholds fixed, the equation error
``E = w_h^T H_r[x_D] + w_c^T c[x_D] - w_s'^T S_d'[z]`` is linear in the play weights, the creep
weights and the *inverse* saturation weights, so a linear least-squares problem gives a first
model; the inverse saturation is then turned into the forward one by eq. 13 (the map is its own
inverse). Parametrising by cumulative slopes instead of weights turns "invertible" into simple
bounds. A nonlinear refinement (analytic Jacobian, :mod:`pihyst.identification`) then minimises the
output error of eq. 9 itself. ``x_D`` is the input delayed by the loop delay, estimated by a
coarse-to-fine scan of the linear stage (:mod:`pihyst.identification`); the start-up skip
and the creep operators are chosen by the rules of :mod:`pihyst.identification`
(docs/delay-and-creep.md).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import DataError, PihystError
from ..files._tables import check_usable
from ..model._creep import Creep
from ..model._delay import history_length
from ..model._modified import ModifiedPI
from ..model._operators import deadzone_thresholds_uniform, thresholds_importance, thresholds_uniform
from ..progress import Progress
from ..validate import is_number, sample_period, unit_label
from . import _solver as fs
from ._alignment import AUTO, parse_lag
from ._auto import SKIP_RULE, auto_skip, creep_plan, excitation_period, pick_tau
from ._delay import check_fit_delay, delay_bound, scan_delay
from ._result import FitResult

__all__ = ["FitResult", "fit"]

MODES = ("invertible", "unconstrained")
SPACINGS = ("uniform", "importance")
INITIAL_STATES = ("auto", "zero", "loop-bottom")

#: Default largest delay tried by ``delay="auto"``: 50 samples or 50 ms, whichever is longer,
#: but at most a quarter of the excitation period (a delay of a whole period is invisible in a
#: periodic record).
DEFAULT_MAX_LAG = 50
DEFAULT_MAX_DELAY_S = 0.05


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
        check_usable(a, name)
    return np.ascontiguousarray(x), np.ascontiguousarray(z)


def _delay_spec(delay, lag, dt: float):
    """``"auto"`` or a delay in seconds, from ``delay`` and its alias ``lag`` (samples)."""
    if lag is not None:
        if not (isinstance(delay, str) and delay.strip().lower() == AUTO):
            raise PihystError(f"give `delay` (seconds) or its alias `lag` (samples), not both; got "
                              f"delay={delay!r} and lag={lag!r}")
        lag = parse_lag(lag, max_lag=None)
        return AUTO if lag == AUTO else lag * dt
    if delay is None:
        return 0.0
    if isinstance(delay, str):
        if delay.strip().lower() == AUTO:
            return AUTO
        raise PihystError(f'`delay` must be "auto", None or a number of seconds >= 0; got {delay!r}')
    if not (is_number(delay) and delay >= 0):
        raise PihystError(f'`delay` must be "auto", None or a number of seconds >= 0; got {delay!r}')
    return float(delay)


def _skip_spec(skip, x) -> tuple[int, str]:
    if isinstance(skip, str):
        if skip.strip().lower() != AUTO:
            raise PihystError(f'`skip` must be "auto" or a number of samples >= 0; got {skip!r}')
        return auto_skip(x), SKIP_RULE
    if isinstance(skip, bool) or not is_number(skip) or int(skip) != skip or skip < 0:
        raise PihystError(f'`skip` must be "auto" or a non-negative number of samples; got {skip!r}')
    return int(skip), "given"


def _creep_spec(creep):
    if creep is None:
        return ()
    if isinstance(creep, str):
        if creep.strip().lower() != AUTO:
            raise PihystError(f'`creep` must be "auto", None or a list of time constants (s); got {creep!r}')
        return AUTO
    try:
        taus = tuple(float(t) for t in np.atleast_1d(np.asarray(creep, dtype=float)))
    except (TypeError, ValueError):
        raise PihystError(f'`creep` must be "auto", None or a list of time constants (s); got {creep!r}') \
            from None
    if not all(math.isfinite(t) and t > 0 for t in taus):
        raise PihystError(f"creep time constants must be positive seconds; got {list(taus)}")
    return taus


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


#: Operator counts beyond which identification is refused (the chapter uses 10 and 4).
MAX_PLAY = 200
MAX_DEADZONE = 50


def _windows(n: int, skip: int, train_fraction: float, train_samples: int | None):
    rest = n - skip
    n_train = int(train_samples) if train_samples is not None else round(rest * train_fraction)
    if train_samples is not None and (int(train_samples) != train_samples or train_samples < 1):
        raise PihystError(f"`train_samples` must be a positive integer; got {train_samples}")
    n_train = min(max(n_train, 1), rest)
    return slice(skip, skip + n_train), slice(skip + n_train, n)


class _Problem:
    """The fixed parts of one identification: record, thresholds, options."""

    def __init__(self, x, z, r, d, n_deadzone, mode, eps, x_off, z_offset, dt, skip, tf, ts):
        self.x, self.z, self.r, self.d, self.m = x, z, r, d, n_deadzone
        self.mode, self.eps, self.x_off, self.z_offset, self.dt = mode, eps, x_off, z_offset, dt
        self.skip, self.tf, self.ts = skip, tf, ts
        self.bounded = mode == "invertible"
        self.free = z_offset == "auto"

    def lag_of(self, delay: float) -> int:
        return history_length(delay, self.dt)

    def windows(self, delay: float):
        """Training and hold-out windows, in aligned samples (output sample - lag)."""
        L = self.lag_of(delay)
        n = self.x.size - L
        if n - self.skip < 4 * (self.r.size + self.m):
            raise DataError(f"a delay of {L} samples leaves too few samples after the skip of {self.skip}")
        return _windows(n, self.skip, self.tf, self.ts)

    def targets(self, rows: slice):
        """Output rows, their offset, dead-zone thresholds (inverse) and the slope bound."""
        zt = self.z[rows]
        z_lo = float(zt.min()) if self.free else float(self.z_offset)
        z_span = float(np.ptp(zt))
        if z_span <= 0:
            raise DataError("the output is constant over the training window; nothing to fit")
        d_inv = deadzone_thresholds_uniform(z_span, self.m) if self.d is None else np.asarray(self.d, float)
        return zt, z_lo, d_inv

    def linear(self, b: fs.Bank, rows: slice, xrows: slice, *, fast: bool = False):
        zt, z_lo, d_inv = self.targets(rows)
        gain = float(np.ptp(zt)) / max(float(np.ptp(self.x[xrows])), 1e-300)
        return fs.linear_stage(b.H[rows], b.C[rows], zt, d_inv, z_lo, self.eps * gain, self.eps,
                               self.bounded, self.free, fast=fast)


@fs.single_thread_blas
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
    dt: float = 1e-3,
    input_unit: str = "um",
    output_unit: str = "um",
    progress=None,
) -> FitResult:
    """Identify a modified PI model, its loop delay and its creep from a measured record.

    Parameters
    ----------
    x, z : measured input and output, same length, sampled every ``dt`` seconds.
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
    progress : ``progress(fraction, stage)`` called as the fit proceeds (:mod:`pihyst.progress`).

    Returns
    -------
    FitResult
    """
    prog = Progress(progress)
    x, z = _check_record(x, z)
    if mode not in MODES:
        raise PihystError(f"`mode` must be one of {MODES}; got {mode!r}")
    if spacing not in SPACINGS:
        raise PihystError(f"`spacing` must be one of {SPACINGS}; got {spacing!r}")
    for name, v, cap in (("n_play", n_play, MAX_PLAY), ("n_deadzone", n_deadzone, MAX_DEADZONE)):
        if int(v) != v or v < 1:
            raise PihystError(f"`{name}` must be a positive integer; got {v}")
        if v > cap:
            raise PihystError(
                f"`{name}` = {v} is more than {cap} operators: the least squares become "
                f"ill-posed and slow long before that; use at most {cap}"
            )
    dt = sample_period(dt, error=PihystError)
    for name, unit in (("input_unit", input_unit), ("output_unit", output_unit)):
        unit_label(name, unit, error=PihystError)
    if not 0 < train_fraction <= 1:
        raise PihystError(f"`train_fraction` must be in (0, 1]; got {train_fraction}")
    delay_spec = _delay_spec(delay, lag, dt)
    if delay_spec != AUTO:
        check_fit_delay(delay_spec, dt, x.size, name="delay" if lag is None else "lag * dt")
    creep_spec = _creep_spec(creep)
    skip, skip_rule = _skip_spec(skip, x)
    # Against the record, once: a candidate delay shortens the aligned record by a few samples,
    # and the window is then cut to fit it, as before.
    if train_samples is not None and is_number(train_samples) and train_samples > x.size - skip:
        raise DataError(
            f"the training window of {int(train_samples)} samples is longer than the "
            f"{x.size - skip} samples after the skip: no hold-out would be left. Shorten it, or "
            "train on everything with train_fraction=1"
        )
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
    if isinstance(y0, str):
        states = {"zero": [np.zeros(r.size)], "loop-bottom": [r.copy()]}.get(
            y0, [np.zeros(r.size), r.copy()]
        )
    else:
        states = [np.asarray(y0, dtype=float)]
    pb = _Problem(x, z, r, d, n_deadzone, mode, eps, x_off, z_offset, dt, skip, train_fraction,
                  train_samples)
    if period is not None and not (is_number(period) and period > 0):
        raise PihystError(f"`period` must be a positive number of seconds or None; got {period!r}")
    if period is None and (delay_spec == AUTO or creep_spec == AUTO):
        period = excitation_period(xs, dt)

    # Creep candidates (the training window is that of the record without delay).
    tr0 = pb.windows(0.0)[0]
    if creep_spec == AUTO:
        plan = creep_plan(period, (tr0.stop - tr0.start) * dt, tr0.stop * dt)
        candidates, creep_rule = plan.taus, plan.reason
    else:
        candidates, creep_rule = creep_spec, ("given" if creep_spec else "off")

    # The delay.
    est = None
    if delay_spec == AUTO:
        hi = _max_delay_samples(max_lag, max_delay, dt, period, x.size)
        with prog.stage("delay scan", 0.7) as sub:
            est = _scan(pb, states[0], candidates[-1:] if creep_spec == AUTO else candidates, hi, sub)
        q = est.samples
        D = round(q) * dt if abs(q - round(q)) < 1e-9 else q * dt
    else:
        D = delay_spec
        if max_lag is not None or max_delay is not None:
            _max_delay_samples(max_lag, max_delay, dt, None, x.size)  # validated, not used

    train, holdout = pb.windows(D)
    L = pb.lag_of(D)
    rows = slice(L + train.start, L + train.stop)
    taus = tuple(candidates)
    if creep_spec == AUTO and len(candidates) > 1:
        with prog.stage("creep time constant", 0.1) as sub:
            taus = (_choose_tau(pb, D, states[0], rows, train, candidates, sub),)

    # Linear stage at the chosen delay, for each initial state; keep the better start-up.
    chosen = None
    with prog.stage("linear stage", 0.1):
        for s0 in states:
            b = fs.bank(x, D, dt, x_off, r, s0, taus)
            w, wc, dd, ws, z_off, _ = pb.linear(b, rows, train)
            full = fs.predict(b.H, b.C, w, wc, dd, ws, z_off)
            early = full[L : rows.stop] - z[L : rows.stop]
            score = float(np.mean(early**2))
            if chosen is None or score < chosen[0]:
                chosen = (score, s0, b, (w, wc, dd, ws, z_off))
    _, s0, b, (w, wc, dd, ws, z_off) = chosen

    sol = None
    if refine:
        with prog.stage("refinement", 1.0 - prog.fraction):
            sol = _refine(pb, b, rows, train, w, wc, dd, ws, z_off)
            w, wc, ws, z_off = sol.w, sol.wc, sol.ws, sol.z_offset
    creep_obj = Creep(tau=list(taus), w=wc) if taus else None
    model = _model(r, w, s0, dd, ws, dt, x_off, z_off, input_unit, output_unit, D, creep_obj)
    fitted = model(x)
    prog.done()
    e = fitted[L:] - z[L:]
    tr = _stats(e[train])
    ho = _stats(e[holdout]) if holdout.stop > holdout.start else (None, None)
    return FitResult(
        model=model, mode=mode, lag=round(D / dt), skip=skip, train=train, holdout=holdout,
        output_range=float(np.ptp(z[L:][skip:])), train_rmse=tr[0], train_max_error=tr[1],
        holdout_rmse=ho[0], holdout_max_error=ho[1], refined=refine,
        x=b.xd[L:], measured=z[L:], fitted=fitted[L:],
        delay=float(D), delay_uncertainty=math.nan if est is None else est.uncertainty * dt,
        delay_method="given" if est is None else "auto",
        delay_evaluations=0 if est is None else est.evaluations,
        creep=creep_obj, creep_rule=creep_rule, skip_rule=skip_rule,
        solver_status=None if sol is None else sol.status,
        solver_message="not refined" if sol is None else sol.message,
        solver_evaluations=0 if sol is None else sol.nfev,
    )


def _choose_tau(pb: _Problem, D: float, s0, rows: slice, xrows: slice, candidates, sub) -> float:
    """The creep time constant by the training residual of eq. 10 (:func:`creep_plan`)."""
    def rss(tau: float) -> float:
        b = fs.bank(pb.x[: rows.stop], D, pb.dt, pb.x_off, pb.r, s0, [tau])
        res = pb.linear(b, rows, xrows, fast=True)[-1]
        return float(res @ res)

    scores = []
    for i, tau in enumerate(candidates):
        scores.append(rss(tau))
        sub(0.7 * (i + 1) / len(candidates))
    k = pick_tau(candidates, scores)
    if scores[k] == min(scores) and 0 < k < len(candidates) - 1:
        # A time constant of its own: refine the minimum between the neighbouring grid points.
        lo, hi = math.log(candidates[k - 1]), math.log(candidates[k + 1])
        sol = minimize_scalar(lambda u: rss(math.exp(u)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-3})
        if sol.fun < scores[k]:
            return float(math.exp(sol.x))
    return float(candidates[k])


def _scan(pb: _Problem, s0, taus, hi: int, sub):
    """The delay scan over ``[0, hi]`` samples on one fixed window of output samples."""
    n = pb.x.size
    tr_lo, tr_hi = pb.windows(0.0)[0], pb.windows(hi * pb.dt)[0]
    rows = slice(tr_lo.start + hi, min(tr_lo.stop, hi + tr_hi.stop))
    if rows.stop - rows.start < 4 * (pb.r.size + pb.m + len(taus)):
        raise DataError(f"the delay search up to {hi} samples leaves too few training samples; "
                        "lower max_delay or give a longer training window")
    xrows = slice(rows.start - hi, min(rows.stop, n))

    def evaluate(q: float):
        b = fs.bank(pb.x[: rows.stop], q * pb.dt, pb.dt, pb.x_off, pb.r, s0, taus)
        res = pb.linear(b, rows, xrows, fast=True)[-1]
        return float(res @ res), res

    n_params = pb.r.size + len(taus) + pb.m - 1 + int(pb.free)
    return scan_delay(evaluate, 0, hi, n_params=n_params, progress=sub)


def _refine(pb: _Problem, b: fs.Bank, rows: slice, xrows: slice, w, wc, d, ws, z_off) -> fs.Refined:
    """Refinement from the linear solution and from the classical PI; the better one."""
    zt = pb.z[rows]
    gain = float(np.ptp(zt)) / max(float(np.ptp(pb.x[xrows])), 1e-300)
    kw = dict(lo_h=pb.eps * gain, lo_s=pb.eps, bounded=pb.bounded, free_offset=pb.free, d=d)
    H, C = b.H[rows], b.C[rows]
    starts = [(w, wc, ws, z_off)]
    if d.size > 1:
        # The classical PI is a special case: starting from it too guarantees that the
        # modified model is never worse than the classical one on the training window.
        A = np.column_stack([H, C] + ([np.ones(zt.size)] if pb.free else []))
        p = np.linalg.lstsq(A, zt - (0.0 if pb.free else z_off), rcond=None)[0]
        if np.all(np.isfinite(p)):
            nh, nc = H.shape[1], C.shape[1]
            starts.append((p[:nh], p[nh : nh + nc], fs.from_slopes(np.ones(d.size)),
                           float(p[-1]) if pb.free else z_off))
    best = None
    for w0, wc0, ws0, zo0 in starts:
        sol = fs.refine(H, C, zt, ws=ws0, w=w0, wc=wc0, z_offset=zo0, **kw)
        if best is None or sol.cost < best.cost:
            best = sol if best is None else fs.Refined(**{**sol.__dict__, "nfev": sol.nfev + best.nfev,
                                                          "njev": sol.njev + best.njev})
        else:
            best = fs.Refined(**{**best.__dict__, "nfev": sol.nfev + best.nfev, "njev": sol.njev + best.njev})
    return best


def _model(r, w, y0, d, ws, dt, x_off, z_off, input_unit, output_unit, delay, creep) -> ModifiedPI:
    return ModifiedPI(r=r, w=w, y0=y0, d=d, ws=ws, dt=dt, x_offset=x_off, z_offset=z_off,
                      input_unit=input_unit, output_unit=output_unit, delay=float(delay), creep=creep)


def _stats(e: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e)))
