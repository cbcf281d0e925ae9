"""The stages of :func:`pihyst.rate.fit_rate` (chapter section 4.2, eq. 13, 17, Fig. 11).

The structure group (thresholds, saturation, offsets) from a base model or keywords, the option
checks, the loop delay, each record's per-rate slopes on the saturation-inverse target (eq. 13),
the straight lines through them (eq. 17, Fig. 11), the joint equation-error fit
(``method="joint"``), the model and the per-record scores.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_function
from ..errors import DataError, IllConditionedError, PihystError
from ..identification._delay import check_fit_delay, delay_bound, scan_delay
from ..model import _kernels as kernels
from ..model._delay import delayed, history_length
from ..model._modified import ModifiedPI, invert_saturation
from ..validate import is_number, sample_period
from . import _kernels as rate_kernels
from ._model import RateDependentPI, check_v_max, record_rate

lsq_linear = lazy_function("scipy.optimize", "lsq_linear")

#: The ways :func:`pihyst.rate.fit_rate` finds ``W_hat`` and ``c``.
RATE_FIT_METHODS = ("lines", "joint", "output")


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


@dataclass(frozen=True)
class _Structure:
    """The rate-independent part the slopes are fitted under: thresholds, saturation, offsets.

    Taken from ``base`` with the keywords overriding it (the ``r, d, ws, y0, x_offset,
    z_offset, dt, input_unit, output_unit`` group of :func:`fit_rate`).
    """

    r: np.ndarray
    d: np.ndarray
    ws: np.ndarray
    d_inv: np.ndarray
    ws_inv: np.ndarray
    y0: np.ndarray
    dt: float
    x_off: float
    z_off: float
    input_unit: str
    output_unit: str


@dataclass(frozen=True)
class _PerRecord:
    """One record's per-rate least-squares fit (section 4.2): slopes ``W`` at rate ``v``."""

    v: float
    W: np.ndarray
    gain: float
    xa: np.ndarray
    za: np.ndarray
    Q: np.ndarray
    target: np.ndarray
    skip: int


@dataclass(frozen=True)
class _Lines:
    """The straight lines of eq. 17 through the per-rate slopes (Fig. 11)."""

    rates: np.ndarray
    S: np.ndarray
    top: float
    lower: float | None
    intercepts: np.ndarray
    coefs: np.ndarray
    r2: np.ndarray


def _structure(base, r, d, ws, y0, dt, x_offset, z_offset, input_unit, output_unit) -> _Structure:
    """The structure group from ``base`` and the keywords; ``r``, ``d``, ``ws`` validated."""

    def pick(value, attr, default):
        if value is not None:
            return value
        return getattr(base, attr) if base is not None else default

    r = pick(r, "r", None)
    if r is None:
        raise PihystError("pass the play thresholds `r` (or a `base` model to take them from)")
    return _checked_structure(
        r, pick(d, "d", np.zeros(1)), pick(ws, "ws", np.ones(1)),
        sample_period(pick(dt, "dt", 1e-3), error=PihystError),
        float(pick(x_offset, "x_offset", 0.0)), float(pick(z_offset, "z_offset", 0.0)),
        pick(y0, "y0", None), pick(input_unit, "input_unit", "um"), pick(output_unit, "output_unit", "um"),
    )


def _checked_structure(r, d, ws, dt, x_off, z_off, y0, input_unit, output_unit) -> _Structure:
    """:class:`_Structure` from explicit parts (``y0`` None: zeros), validated by the model."""
    # The model validates r, d, ws (and the saturation inverse needs positive slopes).
    probe = ModifiedPI(r=r, w=np.ones(len(np.atleast_1d(r))), d=d, ws=ws, dt=dt,
                       x_offset=x_off, z_offset=z_off)
    if np.any(probe.saturation_slopes <= 0):
        raise IllConditionedError(
            f"the saturation slopes {probe.saturation_slopes.tolist()} must all be positive to "
            "map the measured output back through the saturation inverse (eq. 13)",
            part="saturation",
        )
    d_inv, ws_inv = invert_saturation(probe.d, probe.ws)
    return _Structure(r=probe.r, d=probe.d, ws=probe.ws, d_inv=d_inv, ws_inv=ws_inv,
                      y0=np.zeros(probe.r.size) if y0 is None else y0, dt=dt, x_off=x_off, z_off=z_off,
                      input_unit=input_unit, output_unit=output_unit)


def _check_options(lag, skip, eps, method) -> tuple[int, int]:
    for name, v in (("lag", lag), ("skip", skip)):
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise PihystError(f"`{name}` must be a non-negative number of samples; got {v!r}")
    if not (np.isfinite(eps) and eps > 0):
        raise PihystError(f"`eps` must be a positive number; got {eps}")
    if method not in RATE_FIT_METHODS[:2]:
        if method in RATE_FIT_METHODS:
            raise PihystError(f'`method="{method}"` identifies from records without a base model or `r`: '
                              "leave out `base` and `r`")
        raise PihystError(f"`method` must be one of {RATE_FIT_METHODS}; got {method!r}")
    return int(lag), int(skip)


def _delay_stage(parsed, st: _Structure, base, delay, lag: int, max_delay, skip: int, prog):
    """The loop delay ``D`` (s) the records are aligned by, and the scan's estimate (or None)."""
    dt = st.dt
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
            est = _scan_rate_delay(parsed, st.r, st.d_inv, st.ws_inv, st.x_off, st.z_off, dt, skip,
                                   max_delay, sub)
        D = est.samples * dt
    elif is_number(delay) and delay >= 0 and lag == 0:
        D = float(delay)
    else:
        raise PihystError(f'`delay` must be "auto", None or seconds >= 0 (and not with `lag`); got {delay!r}')
    check_fit_delay(D, dt, shortest, name="lag * dt" if delay is None and lag else "delay")
    return D, est


def _per_record_stage(parsed, st: _Structure, D: float, skips) -> list[_PerRecord]:
    """Each record aligned by ``D``, its rate, and its play slopes by least squares on the
    saturation-inverse target (eq. 13); the play operators start at the record's first input."""
    r, dt, x_off, n = st.r, st.dt, st.x_off, st.r.size
    L = history_length(D, dt)
    out = []
    for k, ((x, z, v), skip) in enumerate(zip(parsed, skips, strict=True)):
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
        u = np.empty((za.size, st.d_inv.size))
        kernels.deadzone_bank(za - st.z_off, st.d_inv, u)
        target = (u @ st.ws_inv)[skip:]
        travel = float(np.ptp(xa[skip:]))
        if np.linalg.matrix_rank(Q) < n:
            idle = [i for i in range(n) if 2 * r[i] >= travel]
            raise DataError(
                f"record {k} (rate {v:.4g}) does not determine every play slope: its input "
                f"travel {travel:.4g} does not exceed 2 r_i for operator(s) {idle or 'none'}; "
                "use records that cover the identified input range"
            )
        W, *_ = np.linalg.lstsq(Q, target, rcond=None)
        gain = float(np.ptp(za[skip:])) / max(travel, 1e-300)
        out.append(_PerRecord(v=v, W=W, gain=gain, xa=xa, za=za, Q=Q, target=target, skip=skip))
    return out


def _lines_stage(per: list[_PerRecord], v_max, positive: bool, eps: float) -> _Lines:
    """Straight lines of eq. 17 through the per-rate slopes, with their R^2 (Fig. 11)."""
    rates = np.array([p.v for p in per])
    S = np.array([p.W for p in per])
    if np.ptp(rates) <= 0:
        raise DataError(f"the records must be at 2 or more different rates; got {rates.tolist()}")
    top = float(rates.max()) if v_max is None else check_v_max(v_max)
    if not np.isfinite(top):
        raise PihystError(f"`v_max` must be finite for a fitted model; got {v_max!r}")
    lower = eps * float(np.mean([p.gain for p in per])) if positive else None
    intercepts, coefs = _fit_lines(rates, S, top, lower)
    fitted = intercepts + coefs * rates[:, None]
    ss_res = np.sum((S - fitted) ** 2, axis=0)
    ss_tot = np.sum((S - S.mean(axis=0)) ** 2, axis=0)
    scale = np.maximum(np.max(np.abs(S), axis=0), 1e-300)
    exact = ss_res <= (1e-12 * scale) ** 2 * rates.size
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(exact, 1.0, 1.0 - ss_res / ss_tot)
    return _Lines(rates=rates, S=S, top=top, lower=lower, intercepts=intercepts, coefs=coefs, r2=r2)


def _build_model(st: _Structure, W_hat, c, top: float, D: float, creep=None) -> RateDependentPI:
    return RateDependentPI(
        r=st.r, w=np.diff(W_hat, prepend=0.0), y0=st.y0, d=st.d, ws=st.ws,
        dt=st.dt, x_offset=st.x_off, z_offset=st.z_off,
        input_unit=st.input_unit, output_unit=st.output_unit, c=c, v_max=top,
        delay=D if D else 0.0, creep=creep,  # the fields' defaults without a delay or creep
    )


def _score_stage(model: RateDependentPI, per: list[_PerRecord], st: _Structure, D: float):
    """Output rmse per record of its own frozen slopes and of ``model``, both from rest at the
    record's first (aligned) input, after the record's skip."""
    record_rmse, line_rmse = [], []
    n = st.r.size
    undelayed = model.replace(delay=0.0) if D else model
    for p in per:
        start = undelayed.replace(y0=np.full(n, p.xa[0] - st.x_off))
        frozen = ModifiedPI(r=st.r, w=np.diff(p.W, prepend=0.0), y0=start.y0, d=st.d, ws=st.ws,
                            dt=st.dt, x_offset=st.x_off, z_offset=st.z_off)
        record_rmse.append(float(np.sqrt(np.mean((frozen(p.xa) - p.za)[p.skip:] ** 2))))
        line_rmse.append(float(np.sqrt(np.mean((start(p.xa) - p.za)[p.skip:] ** 2))))
    return np.array(record_rmse), np.array(line_rmse)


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
