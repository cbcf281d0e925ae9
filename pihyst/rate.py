"""The rate-dependent modified PI model (chapter section 4, eq. 15-21) and its identification.

The play slopes depend on the actuation rate, ``W_hi(v) = W_hat_hi + c_i v`` (eq. 17), the
weights follow by differencing (eq. 18), and the thresholds ``r``, ``d`` and the saturation
weights ``w_s`` stay fixed. The rate is ``v(k) = |x(k) - x(k-1)| / T`` with ``v(0) = 0``
(eq. 16 with magnitude), in input units per second: the input ``x`` is expressed in output
units (um) through the actuator's nominal gain, so the chapter's rates run from 0 to about
750 um/s. The rate is clipped to ``[0, v_max]``, the identified range, in the forward model
and in its inverse alike.

The inverse (eq. 20-21) recomputes its parameters from ``w_h(v(k))`` every sample. It needs
a rate before it has produced its output: by default it uses the rate of the desired
trajectory, ``|z_d(k) - z_d(k-1)| / T`` in output units per second, which equals the input
rate wherever the model's overall gain is one (x is in um through the nominal gain); an
explicit rate array can be passed instead (with the forward model's own input rate the
inverse is exact).

Examples
--------
>>> import numpy as np
>>> m = RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.6, 0.3, 0.2], c=[2e-4, 1e-4, 0.0], v_max=800.0)
>>> x = 3.0 + 3.0 * np.sin(np.linspace(0.0, 4.0 * np.pi, 400))
>>> z = m(x)
>>> bool(np.allclose(m.inverse()(z, rate=m.input_rate(x)), x))
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.optimize import lsq_linear

from . import kernels, rate_kernels
from .errors import DataError, IllConditionedError, ModelValidationError, PihystError
from .export import c_array, c_double, c_kernels, header_close, header_open, register_c_exporter
from .model import (
    InverseModifiedPI,
    ModifiedPI,
    _frozen_array,
    _nonpositive,
    _TwoStage,
    invert_play,
    invert_saturation,
)
from .modelfile import common_fields, common_kwargs, number, numbers, register_kind, section
from .validate import signal as as_signal
from .validate import vector as as_vector

__all__ = [
    "InverseRateDependentPI",
    "RateDependentPI",
    "RateFitResult",
    "RateInverseStepper",
    "fit_rate",
    "record_rate",
]


#: The ways :func:`fit_rate` finds ``W_hat`` and ``c``.
RATE_FIT_METHODS = ("lines", "joint")


def _check_v_max(v_max) -> float:
    if isinstance(v_max, bool) or not isinstance(v_max, (int, float, np.floating, np.integer)):
        raise ModelValidationError(f"`v_max` must be a positive number (or inf); got {v_max!r}")
    v = float(v_max)
    if not v > 0:
        raise ModelValidationError(f"`v_max` must be a positive number (or inf); got {v_max!r}")
    return v


def _rates(name: str, rate, n: int) -> np.ndarray:
    v = np.ascontiguousarray(rate, dtype=float).reshape(-1)
    if v.size != n:
        raise ModelValidationError(f"`{name}` must hold one rate per sample ({n}); got {v.size}")
    bad = np.flatnonzero(~(np.isfinite(v) & (v >= 0)))
    if bad.size:
        raise ModelValidationError(
            f"`{name}` must be finite and >= 0 (a speed, eq. 16); sample {bad[0]} is {v[bad[0]]}"
        )
    return v


def _rate_mode(rate) -> int:
    if rate is None or (isinstance(rate, str) and rate == "desired"):
        return rate_kernels.MODE_DESIRED
    if isinstance(rate, str):
        raise ModelValidationError(f'`rate` must be "desired" or rates (input units/s); got {rate!r}')
    return rate_kernels.MODE_RATE


def _state_vector(state, n: int, what: str) -> np.ndarray:
    s = np.array(state, dtype=float).reshape(-1)
    if s.size != n + 1:
        raise ModelValidationError(
            f"`state` must hold the {n} play states and the previous {what} ({n + 1} values); "
            f"got {s.size}"
        )
    if not np.all(np.isfinite(s[:n])):
        raise ModelValidationError(f"the play states in `state` must be finite; got {s[:n].tolist()}")
    if np.isinf(s[n]):
        raise ModelValidationError(
            f"the previous {what} in `state` must be finite (or NaN for none); got {s[n]}"
        )
    return s


@dataclass(frozen=True, eq=False)
class RateDependentPI(_TwoStage):
    """Rate-dependent modified PI model ``z = w_s^T S_d[w_h(v)^T H_r[x - x_offset, y0]]`` (eq. 19).

    Parameters
    ----------
    r, y0, d, ws, dt, x_offset, z_offset, input_unit, output_unit
        As for :class:`~pihyst.model.ModifiedPI`; ``r``, ``d`` and ``ws`` do not depend on rate.
    w : play weights at zero rate, so ``W_hat = cumsum(w)`` are the reference slopes of eq. 17.
    c : rate coefficients ``c_i`` of eq. 17, one per play operator (slope change per unit of
        rate, in output units per input unit per (input unit / s)); default all zero.
    v_max : top of the rate range the model was identified over, in input units per second;
        rates are clipped to it (default ``inf``: no clipping).

    The state of a run is the play states followed by the previous input sample (``NaN``
    before the first sample, so that ``v(0) = 0``); see :meth:`initial_state`.

    Examples
    --------
    >>> m = RateDependentPI(r=[0.0, 1.0], w=[0.6, 0.4], c=[1e-3, 0.0], dt=1e-3)
    >>> m.slopes_at(100.0).tolist()
    [0.7, 1.0]
    >>> bool(np.array_equal(m.replace(c=[0.0, 0.0])([0.0, 2.0, 1.0]),
    ...                     m.at_rate(0.0)([0.0, 2.0, 1.0])))
    True
    """

    c: np.ndarray | None = None
    v_max: float = math.inf

    kind: ClassVar[str] = "rate-dependent-pi"
    _run_kernel: ClassVar = rate_kernels.rate_forward
    _step_kernel: ClassVar = rate_kernels.rate_forward_step

    def __post_init__(self) -> None:
        super().__post_init__()
        c = np.zeros(self.r.size) if self.c is None else as_vector("c", self.c)
        if c.size != self.r.size:
            raise ModelValidationError(
                f"`c` must hold one rate coefficient per play operator ({self.r.size}); got {c.size}"
            )
        object.__setattr__(self, "c", _frozen_array(c))
        object.__setattr__(self, "v_max", _check_v_max(self.v_max))
        object.__setattr__(self, "_dc", _frozen_array(np.diff(c, prepend=0.0)))

    @classmethod
    def from_rate_independent(cls, model: ModifiedPI, c, *, v_max: float = math.inf):
        """The model whose zero-rate part is ``model`` and whose slopes move by ``c`` (eq. 17)."""
        return cls(
            r=model.r, w=model.w, y0=model.y0, d=model.d, ws=model.ws, dt=model.dt,
            x_offset=model.x_offset, z_offset=model.z_offset,
            input_unit=model.input_unit, output_unit=model.output_unit, c=c, v_max=v_max,
        )

    # -- slopes -------------------------------------------------------------------------------
    @property
    def W_hat(self) -> np.ndarray:
        """Reference slopes at zero rate, ``W_hat_hi`` of eq. 17 (``cumsum(w)``)."""
        return self.slopes

    def slopes_at(self, v) -> np.ndarray:
        """``W_h(v) = W_hat + c v`` (eq. 17); ``v`` a rate or an array of rates (rows)."""
        v = np.clip(np.asarray(v, dtype=float), 0.0, self.v_max)
        return self.W_hat + self.c * v[..., None]

    def weights_at(self, v) -> np.ndarray:
        """Play weights at rate ``v``: differencing eq. 17 (eq. 18) gives ``w + v diff(c)``.

        Written this way, ``weights_at(0)`` is ``w`` exactly.
        """
        v = np.clip(np.asarray(v, dtype=float), 0.0, self.v_max)
        return self.w + self._dc * v[..., None]

    def at_rate(self, v: float) -> ModifiedPI:
        """The rate-independent model frozen at rate ``v`` (clipped to ``[0, v_max]``)."""
        v = float(v)
        if not np.isfinite(v) or v < 0:
            raise ModelValidationError(f"the rate must be a finite number >= 0; got {v}")
        return ModifiedPI(
            r=self.r, w=self.weights_at(v), y0=self.y0, d=self.d, ws=self.ws, dt=self.dt,
            x_offset=self.x_offset, z_offset=self.z_offset,
            input_unit=self.input_unit, output_unit=self.output_unit,
        )

    def rate_independent(self, v: float = 0.0) -> ModifiedPI:
        """Same as :meth:`at_rate`, at zero rate by default (the reference model of eq. 17)."""
        return self.at_rate(v)

    def input_rate(self, x) -> np.ndarray:
        """The rate this model sees on input ``x`` from rest: ``|x(k) - x(k-1)| / T``, ``v(0) = 0``.

        Clipped to ``[0, v_max]`` like the model itself.
        """
        x = as_signal(x)
        return rate_kernels._reference_rates(x, np.nan, self.dt, self.v_max)

    def _rate_ends(self) -> list[float]:
        return [0.0, self.v_max] if np.isfinite(self.v_max) else [0.0]

    @property
    def is_well_conditioned(self) -> bool:
        """True when every slope is positive at every rate in ``[0, v_max]``."""
        return not self.conditioning_problems()

    def conditioning_problems(self) -> list[str]:
        """Why eq. 21 is not an exact inverse at some rate in ``[0, v_max]`` (empty when it is).

        The slopes are linear in rate, so checking both ends of the range is enough.
        """
        out = []
        for v in self._rate_ends():
            W = self.slopes_at(v)
            for i in _nonpositive(W):
                out.append(f"play slope W_h{i}(v = {v:g}) = {W[i]:.6g} is not positive")
        if not np.isfinite(self.v_max):
            for i in np.flatnonzero(self.c < 0):
                out.append(
                    f"c_{i} = {self.c[i]:.6g} < 0 makes W_h{i}(v) negative at high rates and "
                    "v_max is unbounded: set `v_max` to the identified rate range"
                )
        Ws = self.saturation_slopes
        for i in _nonpositive(Ws):
            out.append(
                f"saturation slope W_s{i} = {Ws[i]:.6g} is not positive from y = {self.d[i]:g}"
            )
        return out

    def inverse(self, *, force: bool = False) -> InverseRateDependentPI:
        """The rate-dependent inverse (eq. 20-21).

        Raises
        ------
        IllConditionedError
            When some slope is zero or negative at a rate in ``[0, v_max]`` (eq. 21 then
            divides by zero or gives a non-monotone "inverse"); ``force=True`` returns it
            anyway, marked ``forced``.
        """
        return InverseRateDependentPI(self, forced=force and bool(self.conditioning_problems()))

    # -- running ------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """``y0`` followed by ``NaN`` (no previous input sample yet, so ``v(0) = 0``)."""
        return np.concatenate([self.y0, [np.nan]])

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        return _state_vector(state, self.r.size, "input sample")

    def _kernel_args(self, s):
        return (self.r, self.w, self._dc, self.v_max, self.dt, s, self.d, self.ws,
                self.x_offset, self.z_offset)



@dataclass(frozen=True, eq=False)
class InverseRateDependentPI:
    """Inverse rate-dependent modified PI (eq. 20-21): desired output z in, actuator input x out.

    Every sample, the slopes ``W_h(v(k))``, weights ``w_h(v(k))``, inverse weights ``w'(k)`` and
    thresholds ``r'(k)`` are recomputed by eq. 21. The state carried between samples is the
    play states of the *forward* model (they do not depend on rate), followed by the previous
    desired output; the inverse play states are eq. 21's ``y'_0`` formula applied to those
    forward states at the current rate. So when ``r'(k)`` changes the inverse stays consistent
    with the forward model, and with the forward model's own input rate the inverse is exact.

    Parameters
    ----------
    model : the forward :class:`RateDependentPI`.
    forced : allow an ill-conditioned model (the output is then not an inverse).

    Notes
    -----
    Rate used (``rate=None`` in :meth:`run`): the desired trajectory's rate
    ``|z(k) - z(k-1)| / T`` (``v(0) = 0``) in output units per second, taken as the input
    rate because x is in output units through the nominal gain. Pass ``rate=`` for another.
    Solving each sample for the output's own rate instead would make the forward model
    reproduce z exactly, but that recursion, ``x(k) = F(z(k), |x(k) - x(k-1)| / T)``,
    amplifies a perturbation of ``x(k-1)`` by about ``|sum_i (c_i - c_{i-1}) H_i| / (W T)``
    per sample, near 1 for typical fits at 1 kHz: the command chatters, so it is not offered.
    """

    model: RateDependentPI
    forced: bool = False

    kind: ClassVar[str] = "inverse-rate-dependent-pi"
    _d_inv: np.ndarray = field(init=False, repr=False)
    _ws_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, RateDependentPI):
            raise ModelValidationError(
                f"`model` must be a RateDependentPI; got {type(self.model).__name__}"
            )
        if not isinstance(self.forced, bool):
            raise ModelValidationError(f"`forced` must be True or False; got {self.forced!r}")
        problems = self.model.conditioning_problems()
        if problems and not self.forced:
            m = self.model
            W = np.min([m.slopes_at(v) for v in m._rate_ends()], axis=0)
            if not np.isfinite(m.v_max):
                W = np.where(m.c < 0, -np.inf, W)
            part = "play" if np.any(W <= 0) else "saturation"
            W = W if part == "play" else m.saturation_slopes
            bad = _nonpositive(W)
            raise IllConditionedError(
                "the rate-dependent model is ill-conditioned over its rate range [0, "
                f"{m.v_max:g}], so eq. 21 does not give an inverse: " + "; ".join(problems)
                + ". Pass force=True (CLI: --force) for the eq. 21 parameters anyway, lower "
                "`v_max`, or refit with positive slopes.",
                part=part,
                indices=bad,
                slopes=W[bad],
            )
        d_inv, ws_inv = invert_saturation(self.model.d, self.model.ws)
        object.__setattr__(self, "_d_inv", _frozen_array(d_inv))
        object.__setattr__(self, "_ws_inv", _frozen_array(ws_inv))

    # -- description ----------------------------------------------------------------------------
    @property
    def n_play(self) -> int:
        return self.model.n_play

    @property
    def n_deadzone(self) -> int:
        return self.model.n_deadzone

    @property
    def dt(self) -> float:
        return self.model.dt

    @property
    def v_max(self) -> float:
        return self.model.v_max

    @property
    def x_offset(self) -> float:
        return self.model.x_offset

    @property
    def z_offset(self) -> float:
        return self.model.z_offset

    @property
    def input_unit(self) -> str:
        """Unit of the inverse's input, the desired output z."""
        return self.model.output_unit

    @property
    def output_unit(self) -> str:
        """Unit of the inverse's output, the actuator input x."""
        return self.model.input_unit

    @property
    def saturation_inverse(self) -> tuple[np.ndarray, np.ndarray]:
        """``(d', w_s')`` of the fixed saturation inverse (eq. 13, rate-independent)."""
        return self._d_inv, self._ws_inv

    def parameters_at(self, v: float) -> tuple[np.ndarray, np.ndarray]:
        """The inverse play thresholds and weights ``(r'(v), w'(v))`` at rate ``v`` (eq. 21)."""
        m = self.model
        rp, wp, _ = invert_play(m.r, m.weights_at(float(v)), m.y0)
        return rp, wp

    def at_rate(self, v: float) -> InverseModifiedPI:
        """The rate-independent inverse frozen at rate ``v`` (eq. 13 on ``w_h(v)``)."""
        return self.model.at_rate(v).inverse(force=self.forced)

    def inverse(self, *, force: bool = False) -> RateDependentPI:
        """The forward model back."""
        return self.model

    def to_dict(self) -> dict:
        """The model-file representation (see :mod:`pihyst.modelfile`)."""
        from .modelfile import model_to_dict

        return model_to_dict(self)

    # -- running --------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The forward model's ``y0`` followed by ``NaN`` (no previous desired sample yet)."""
        return np.concatenate([self.model.y0, [np.nan]])

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        return _state_vector(state, self.model.r.size, "desired output")

    def _kernel_params(self) -> tuple:
        m = self.model
        return (m.r, m.W_hat, m.c, m.v_max, m.dt)

    def _tail_params(self) -> tuple:
        return (self._d_inv, self._ws_inv, self.model.z_offset, self.model.x_offset)

    def run(self, z, state=None, *, rate=None) -> tuple[np.ndarray, np.ndarray]:
        """Invert a desired output signal from ``state``; return ``(x, state)``.

        ``rate``: ``None`` or ``"desired"`` for the desired trajectory's own rate, or an array
        of rates (input units per second, one per sample, clipped to ``[0, v_max]``); see the
        class notes.
        Chunked runs passing the state along equal one whole run.
        """
        z = as_signal(z)
        s = self._state(state)
        mode = _rate_mode(rate)
        v = _rates("rate", rate, z.size) if mode == rate_kernels.MODE_RATE else np.zeros(z.size)
        out = np.empty_like(z)
        rate_kernels.rate_inverse(z, v, mode, *self._kernel_params(), s, *self._tail_params(), out)
        return out, s

    def __call__(self, z, *, rate=None) -> np.ndarray:
        """Actuator input for a whole desired output signal, from the initial state."""
        return self.run(z, rate=rate)[0]

    def step(self, z: float, state, *, rate=None) -> tuple[float, np.ndarray]:
        """One sample: return ``(x, new_state)``; ``state`` is not modified."""
        st = self.stepper(state)
        x = st.step(z, rate)
        return x, st.state

    def stepper(self, state=None) -> RateInverseStepper:
        """A sample-by-sample evaluator for real-time loops (keeps its own state copy)."""
        return RateInverseStepper(self, self._state(state))


class RateInverseStepper:
    """Sample-by-sample rate-dependent inverse (eq. 20-21) with its state carried along."""

    __slots__ = ("_head", "_s", "_tail", "_work")

    def __init__(self, inverse: InverseRateDependentPI, state: np.ndarray):
        self._s = np.array(state, dtype=float)
        self._head = inverse._kernel_params()
        self._tail = inverse._tail_params()
        self._work = np.empty((3, inverse.n_play))

    def step(self, z: float, rate=None) -> float:
        """Advance one sample; ``rate`` as in :meth:`InverseRateDependentPI.run` (a number)."""
        mode = _rate_mode(rate)
        v = 0.0
        if mode == rate_kernels.MODE_RATE:
            v = float(rate)
            if not (math.isfinite(v) and v >= 0):
                raise ModelValidationError(f"`rate` must be a finite number >= 0; got {rate!r}")
        return rate_kernels.rate_inverse_step(float(z), v, mode, *self._head, self._s,
                                              *self._tail, self._work)

    @property
    def state(self) -> np.ndarray:
        """A copy of the current state (forward play states, previous desired output)."""
        return self._s.copy()


# -- identification (section 4.2) ------------------------------------------------------------
def record_rate(x, dt: float) -> float:
    """The constant rate of a sawtooth or triangle record: the median of ``|x(k) - x(k-1)| / T``.

    The median ignores the few samples at reversals and at a sawtooth's fly-back.
    """
    x = as_signal(x)
    if x.size < 2:
        raise DataError(f"a rate record needs at least 2 samples; got {x.size}")
    return float(np.median(np.abs(np.diff(x)))) / dt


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
    skip: int = 0,
    positive: bool = True,
    eps: float = 1e-3,
    v_max: float | None = None,
    method: str = "lines",
    input_unit: str | None = None,
    output_unit: str | None = None,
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
    lag : samples by which the output lags the input. skip : start-up samples of each record
        left out of the regressions (the play operators still run over them).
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
    dt = float(pick(dt, "dt", 1e-3))
    x_off = float(pick(x_offset, "x_offset", 0.0))
    z_off = float(pick(z_offset, "z_offset", 0.0))
    if not (np.isfinite(dt) and dt > 0):
        raise PihystError(f"`dt` must be a positive number of seconds; got {dt}")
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
    rate_list, slopes, gains, aligned, regressions = [], [], [], [], []
    for k, (x, z, v) in enumerate(parsed):
        xa, za = x[: x.size - lag], z[lag:]
        if xa.size - skip < 2 * n:
            raise DataError(
                f"record {k}: {xa.size - skip} samples after lag {lag} and skip {skip}; "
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
    top = float(rates_arr.max()) if v_max is None else _check_v_max(v_max)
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
    )
    record_rmse, line_rmse = [], []
    for (xa, za, _), W in zip(aligned, S, strict=True):
        start = model.replace(y0=np.full(n, xa[0] - x_off))
        frozen = ModifiedPI(r=r, w=np.diff(W, prepend=0.0), y0=start.y0, d=d, ws=ws, dt=dt,
                            x_offset=x_off, z_offset=z_off)
        record_rmse.append(float(np.sqrt(np.mean((frozen(xa) - za)[skip:] ** 2))))
        line_rmse.append(float(np.sqrt(np.mean((start(xa) - za)[skip:] ** 2))))
    return RateFitResult(
        model=model, rates=rates_arr, slopes_per_rate=S, intercepts=intercepts,
        coefficients=coefs, r_squared=r2, record_rmse=np.array(record_rmse),
        line_rmse=np.array(line_rmse), positive=positive, lag=lag, skip=skip, method=method,
    )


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
        v = rate_kernels._reference_rates(xa, np.nan, dt, top)[skip:]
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


# -- model files -------------------------------------------------------------------------------
def _rate_section(m: RateDependentPI) -> dict:
    return {"c": m.c.tolist(), "v_max": m.v_max if np.isfinite(m.v_max) else None}


def _read_rate(doc: dict) -> dict:
    rate = section(doc, "rate")
    if rate.get("v_max") is None:
        v_max = math.inf
    else:
        v_max = number(rate, "v_max", where="rate")
    return {"c": numbers(rate, "c", where="rate"), "v_max": v_max}


def _encode(m: RateDependentPI) -> dict:
    return {**common_fields(m), "rate": _rate_section(m)}


def _decode(doc: dict) -> RateDependentPI:
    return RateDependentPI(**common_kwargs(doc), **_read_rate(doc))


def _encode_inverse(inv: InverseRateDependentPI) -> dict:
    # The inverse parameters change every sample (eq. 21), so the file holds the forward
    # model's zero-rate play, saturation and rate sections; units and offsets are named for
    # the inverse's own input (the desired output) and output, as for every inverse kind.
    m = inv.model
    doc = _encode(m)
    doc["kind"] = inv.kind
    doc["units"] = {"input": m.output_unit, "output": m.input_unit}
    doc["offset"] = {"input": m.z_offset, "output": m.x_offset}
    doc["forced"] = inv.forced
    return doc


def _decode_inverse(doc: dict) -> InverseRateDependentPI:
    from .errors import ModelFileError

    forced = doc.get("forced", False)
    if not isinstance(forced, bool):
        raise ModelFileError(f'"forced" must be true or false; got {forced!r}')
    kw = common_kwargs(doc)
    kw["input_unit"], kw["output_unit"] = kw["output_unit"], kw["input_unit"]
    return InverseRateDependentPI(RateDependentPI(**kw, **_read_rate(doc)), forced=forced)


register_kind("rate-dependent-pi", RateDependentPI, _encode, _decode)
register_kind("inverse-rate-dependent-pi", InverseRateDependentPI, _encode_inverse, _decode_inverse)


# -- C export ----------------------------------------------------------------------------------
def _c_clip(p: str) -> str:
    return f"if ({p}_has_v_max && v > {p}_v_max) v = {p}_v_max;"


def export_c_rate(model, prefix: str) -> str:
    """C header of the rate-dependent inverse (eq. 20-21) and forward model (eq. 19).

    The step functions repeat the compiled kernels operation by operation: the desired-rate
    inverse ``<prefix>_inverse_step``, the explicit-rate ``<prefix>_inverse_step_rate`` and
    the forward ``<prefix>_forward_step``, each recomputing ``W(v)``, ``w(v)``, ``r'(k)`` and
    ``w'(k)`` every sample. Registered with :func:`pihyst.export.register_c_exporter`.
    """
    inv = model.inverse() if isinstance(model, RateDependentPI) else model
    if inv.forced:
        raise PihystError(
            "refusing to export a forced rate-dependent inverse of an ill-conditioned model: it "
            "is not an inverse. Refit with positive slopes (fit_rate(positive=True)) or lower v_max."
        )
    m = inv.model
    p = prefix
    n, nd = m.n_play, m.n_deadzone
    d_inv, ws_inv = inv.saturation_inverse
    finite = bool(np.isfinite(m.v_max))
    out = [
        header_open(p, model, "rate-dependent modified PI feedforward controller (eq. 16-21)"),
        f"#define {p.upper()}_N_PLAY {n}\n#define {p.upper()}_N_DEADZONE {nd}\n\n",
        f"/* forward model (eq. 17-19): x in {m.input_unit}, z in {m.output_unit}, rate in "
        f"{m.input_unit}/s */\n",
        c_array(f"{p}_r", m.r),
        c_array(f"{p}_w_hat", m.w),
        c_array(f"{p}_W_hat", m.W_hat),
        c_array(f"{p}_c", m.c),
        c_array(f"{p}_dc", m._dc),
        c_array(f"{p}_y0", m.y0),
        c_array(f"{p}_d", m.d),
        c_array(f"{p}_ws", m.ws),
        "/* saturation inverse (eq. 13, rate-independent) */\n",
        c_array(f"{p}_inv_d", d_inv),
        c_array(f"{p}_inv_ws", ws_inv),
        f"static const double {p}_dt = {c_double(m.dt)};\n",
        f"static const int {p}_has_v_max = {int(finite)};\n",
        f"static const double {p}_v_max = {c_double(m.v_max if finite else 0.0)};\n",
        f"static const double {p}_x_offset = {c_double(m.x_offset)};\n",
        f"static const double {p}_z_offset = {c_double(m.z_offset)};\n",
        c_kernels(p),
        f"""
typedef struct {{
    double inv_s[{n}];  /* forward play states as tracked by the inverse */
    double z_prev;      /* previous desired output */
    int inv_started;
    double fwd_s[{n}];  /* forward model play states */
    double x_prev;      /* previous forward input */
    int fwd_started;
}} {p}_state;

static inline void {p}_init({p}_state *st)
{{
    for (int i = 0; i < {n}; ++i) {{
        st->inv_s[i] = {p}_y0[i];
        st->fwd_s[i] = {p}_y0[i];
    }}
    st->z_prev = 0.0;
    st->x_prev = 0.0;
    st->inv_started = 0;
    st->fwd_started = 0;
}}

/* v = |a(k) - a(k-1)| / T (eq. 16), 0 for the first sample, clipped to v_max. */
static inline double {p}_rate(double a, double prev, int started)
{{
    if (!started) return 0.0;
    double v = (a - prev) / {p}_dt;
    if (v < 0.0) v = -v;
    {_c_clip(p)}
    return v;
}}

/* Eq. 20-21 at rate v: recompute W(v), w(v), r'(k), w'(k); the inverse play states are the
 * y0' formula applied to the forward play states, which then advance with the output. */
static inline double {p}_inverse_at(double *s, double z, double v)
{{
    double W[{n}], wv[{n}], sp[{n}];
    double u = {p}_saturation(z - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {nd});
    double W_prev = 0.0;
    for (int i = 0; i < {n}; ++i) {{
        W[i] = {p}_W_hat[i] + {p}_c[i] * v;
        wv[i] = W[i] - W_prev;
        W_prev = W[i];
    }}
    double tail = 0.0;
    for (int i = {n} - 1; i >= 0; --i) {{
        sp[i] = W[i] * s[i] + tail;
        tail += wv[i] * s[i];
    }}
    double acc = u / wv[0];
    double wr = wv[0] * {p}_r[0];
    for (int i = 1; i < {n}; ++i) {{
        wr += wv[i] * {p}_r[i];
        double rp = W[i] * {p}_r[i] - wr, q = sp[i];
        if (q > u + rp) q = u + rp;
        if (q < u - rp) q = u - rp;
        acc -= wv[i] / (W[i] * W[i - 1]) * q;
    }}
    for (int i = 0; i < {n}; ++i) {{
        double lo = acc - {p}_r[i], hi = acc + {p}_r[i], q = s[i];
        if (q > hi) q = hi;
        if (q < lo) q = lo;
        s[i] = q;
    }}
    return acc + {p}_x_offset;
}}

/* Feedforward controller with the desired trajectory's rate: desired z -> actuator input x. */
static inline double {p}_inverse_step({p}_state *st, double z)
{{
    double v = {p}_rate(z, st->z_prev, st->inv_started);
    st->z_prev = z;
    st->inv_started = 1;
    return {p}_inverse_at(st->inv_s, z, v);
}}

/* The same with an explicit rate v ({m.input_unit}/s, clipped to [0, v_max]). */
static inline double {p}_inverse_step_rate({p}_state *st, double z, double v)
{{
    if (v < 0.0) v = 0.0;
    {_c_clip(p)}
    st->z_prev = z;
    st->inv_started = 1;
    return {p}_inverse_at(st->inv_s, z, v);
}}

/* Forward model (eq. 19): actuator input x -> predicted output z. */
static inline double {p}_forward_step({p}_state *st, double x)
{{
    double v = {p}_rate(x, st->x_prev, st->fwd_started);
    st->x_prev = x;
    st->fwd_started = 1;
    double xr = x - {p}_x_offset, acc = 0.0, acc_c = 0.0;
    for (int i = 0; i < {n}; ++i) {{
        double lo = xr - {p}_r[i], hi = xr + {p}_r[i], q = st->fwd_s[i];
        if (q > hi) q = hi;
        if (q < lo) q = lo;
        st->fwd_s[i] = q;
        acc += {p}_w_hat[i] * q;
        acc_c += {p}_dc[i] * q;
    }}
    return {p}_saturation(acc + v * acc_c, {p}_d, {p}_ws, {nd}) + {p}_z_offset;
}}
""",
        header_close(p),
    ]
    return "".join(out)


register_c_exporter(RateDependentPI, export_c_rate)
register_c_exporter(InverseRateDependentPI, export_c_rate)
