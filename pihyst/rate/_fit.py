"""Identification of the rate-dependent modified PI model (chapter section 4.2, eq. 17, Fig. 11).

Constant-rate records give one set of play slopes each (least squares on the play outputs,
with the measured output mapped back through the saturation inverse, eq. 13); straight lines
of the slopes against rate give ``W_hat`` and ``c`` of eq. 17 (``method="lines"``), or one
joint least-squares fit over all records gives them directly (``method="joint"``). Without a
base model, the whole model is identified from measured records (``method="output"``,
:mod:`pihyst.rate._records`). The stages live in :mod:`pihyst.rate._stages`, the result in
:mod:`pihyst.rate._result`.

The methods of :func:`fit_rate`:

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

    ``"output"`` (without ``base`` and ``r`` only): the joint fit of eq. 19's output error
    over all records, saturation and offset included, started from the joint equation-error
    fit and from the rate-independent joint fit (``c = 0``); the better is kept.
"""

from __future__ import annotations

import math

from ..errors import DataError, PihystError
from ..identification._solver import single_thread_blas
from ..model._modified import ModifiedPI
from ..progress import Progress
from ._records import fit_from_records
from ._result import RateFitResult
from ._stages import (
    RATE_FIT_METHODS,
    _build_model,
    _check_options,
    _delay_stage,
    _fit_joint,
    _lines_stage,
    _parse_records,
    _per_record_stage,
    _score_stage,
    _structure,
)

__all__ = ["RATE_FIT_METHODS", "RateFitResult", "fit_rate"]


@single_thread_blas
def fit_rate(
    records,
    *,
    base: ModifiedPI | None = None, r=None, d=None, ws=None, y0=None,
    x_offset: float | None = None, z_offset: float | None = None, dt: float | None = None,
    input_unit: str | None = None, output_unit: str | None = None,
    rates=None, v_max: float | None = None, positive: bool = True, method: str | None = None,
    lag: int = 0, delay: float | str | None = None, max_delay: float | None = None,
    skip: int | str | None = None,
    n_play: int = 10, n_deadzone: int = 4, creep="auto", validate: bool = True,
    eps: float = 1e-3, output_lag: str = "auto", progress=None,
) -> RateFitResult:
    """Identify a rate-dependent modified PI model from records at several rates (section 4.2).

    Two ways in. With the thresholds fixed (``base`` or ``r``: the chapter's section 4.2), the
    measured output is mapped back through the exact saturation inverse (eq. 13), and the play
    slopes of each record follow by linear least squares on the play outputs of its input;
    then a straight line per slope against rate gives ``W_hat_i`` and ``c_i`` (eq. 17,
    Fig. 11). Without ``base`` and ``r``, the whole model is identified from measured records
    (``method="output"``, :mod:`pihyst.rate._records`): the structure, delay,
    skip and creep by :func:`pihyst.fit`, then one joint output-error fit of eq. 19 over all
    records that contains the rate-independent fit (``c = 0``) as a candidate, scored per
    record against the rate-independent model and by leave-one-rate-out validation.

    Parameters
    ----------
    records : list of ``(x, z)``, ``(x, z, rate)``, ``{"x", "z"[, "rate"]}``, or objects with
        ``x``, ``z``, ``dt`` (and optionally ``name``, ``skip``) such as
        ``pihyst.identification.Record``: input (output units through the nominal gain) and
        measured output at different rates.

    Structure group (held fixed; only with ``base`` or ``r``):

    base : a rate-independent model whose ``r``, ``d``, ``ws``, offsets, ``dt`` and units are
        used (each can be overridden by the keywords below).
    r, d, ws : play thresholds, dead-zone thresholds and saturation weights, held fixed.
    y0 : initial play states of the returned model (default: ``base.y0``, else zeros). Each
        record's play operators start at the record's first input (at rest).
    x_offset, z_offset, dt, input_unit, output_unit : as for :class:`RateDependentPI`.

    Rate group:

    rates : one rate per record (input units per second); default :func:`record_rate`, on the
        moving part of each record after its skip.
    v_max : top of the rate range (default: the largest record rate; from records without
        `base` and `r`, the largest 99th percentile of their per-sample rates after the skip).
    positive : fit each line by its values at zero rate and at ``v_max``, bounded below by
        ``eps`` times the records' mean gain, so every slope stays positive over ``[0, v_max]``
        and the inverse exists; ``False`` gives plain least-squares lines.
    method : how the model's ``W_hat`` and ``c`` are found (default ``"lines"`` with ``base``
        or ``r``, ``"output"`` without).

        The three are described in the module docstring; ``slopes_per_rate``, ``intercepts``,
        ``coefficients`` and ``r_squared`` are the per-record slopes and their lines (Fig. 11)
        for all three.

    Delay and window group:

    lag : samples by which the output lags the input (an alias: ``delay = lag * dt``).
    delay : the loop delay in seconds (fractional), or ``"auto"``: the delay minimising the
        summed residual of the per-record slope fits (the scan of :mod:`pihyst.identification`
        over ``[0, max_delay]``, default 50 samples or 50 ms, whichever is longer; uncertainty
        from the residual's curvature). Default ``None``: ``base.delay`` with a base model,
        else ``lag * dt``; from records, ``"auto"`` as for :func:`pihyst.fit`. The records are
        aligned by it and the returned model carries it.
    max_delay : the largest delay ``"auto"`` tries (s).
    skip : start-up samples of each record left out of the regressions (the play operators
        still run over them); default 0 with ``base`` or ``r``, else ``"auto"`` per record
        (:func:`pihyst.identification.auto_skip`; a Record's own ``skip`` wins).

    Identification from records group (without ``base`` and ``r`` only):

    n_play, n_deadzone, creep : as for :func:`pihyst.fit`.
    validate : fit every candidate on all rates but one, score it on the left-out one
        (leave-one-rate-out); the candidate of lowest mean error is returned.
    output_lag : ``"auto"``: hysteresis plus an output lag is a candidate too (docs/output-lag.md).

    Solver group: ``eps``, the positivity bound's fraction of the mean gain; ``progress(fraction, stage)``.

    Returns
    -------
    RateFitResult
    """
    if base is not None and not isinstance(base, ModifiedPI):
        raise PihystError(f"`base` must be a ModifiedPI; got {type(base).__name__}")
    if base is None and r is None and d is None and ws is None:
        return fit_from_records(
            records, rates=rates, dt=dt, delay="auto" if delay is None else delay, lag=lag,
            max_delay=max_delay, skip="auto" if skip is None else skip, positive=positive, eps=eps,
            v_max=v_max, method="output" if method is None else method, n_play=n_play,
            n_deadzone=n_deadzone, creep=creep, validate=validate, input_unit=input_unit,
            output_unit=output_unit, output_lag=output_lag, progress=progress,
        )
    if output_lag not in ("auto", "none", None):  # with a base model no lag is fitted: refuse a typo only
        raise PihystError(f'`output_lag` must be "auto" or "none"; got {output_lag!r}')
    method = method or "lines"
    st = _structure(base, r, d, ws, y0, dt, x_offset, z_offset, input_unit, output_unit)
    lag, skip = _check_options(lag, 0 if skip is None else skip, eps, method)
    parsed = _parse_records(records, rates, st.dt)
    if len(parsed) < 2:
        raise DataError(f"fitting lines against rate needs records at 2 or more rates; got {len(parsed)}")
    prog = Progress(progress)
    D, est = _delay_stage(parsed, st, base, delay, lag, max_delay, skip, prog)
    per = _per_record_stage(parsed, st, D, [skip] * len(parsed))
    lines = _lines_stage(per, v_max, positive, eps)
    W_hat, c = lines.intercepts, lines.coefs
    if method == "joint":
        W_hat, c = _fit_joint([(p.Q, p.target, p.xa) for p in per], st.r, skip, st.dt, lines.top,
                              lines.lower)
    model = _build_model(st, W_hat, c, lines.top, D)
    record_rmse, line_rmse = _score_stage(model, per, st, D)
    prog.done()
    return RateFitResult(
        model=model, rates=lines.rates, slopes_per_rate=lines.S, intercepts=lines.intercepts,
        coefficients=lines.coefs, r_squared=lines.r2, record_rmse=record_rmse,
        line_rmse=line_rmse, positive=positive, lag=round(D / st.dt), skip=skip, method=method,
        delay=D, delay_uncertainty=math.nan if est is None else est.uncertainty * st.dt,
        delay_method="given" if est is None else "auto",
    )
