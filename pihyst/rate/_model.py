"""The rate-dependent modified PI model and its inverse (chapter section 4, eq. 15-21).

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

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, cast

import numpy as np

from ..errors import DataError, IllConditionedError, ModelValidationError
from ..model._delay_state import DelayCreep, as_checked, out_array
from ..model._modified import (
    InverseModifiedPI,
    ModifiedPI,
    _frozen_array,
    _nonpositive,
    _TwoStage,
    creep_only_problems,
    invert_play,
    invert_saturation,
)
from ..validate import number
from ..validate import signal as as_signal
from ..validate import vector as as_vector
from . import _kernels as rate_kernels

__all__ = [
    "STILL_SIGMAS",
    "InverseRateDependentPI",
    "RateDependentPI",
    "RateInverseStepper",
    "check_v_max",
    "record_rate",
]


def check_v_max(v_max) -> float:
    """``v_max`` as a float: a positive rate in input units per second, or ``inf`` (no clipping).

    Raises
    ------
    ModelValidationError
        When ``v_max`` is not a positive number or ``inf``; the message quotes it.
    """
    if isinstance(v_max, (float, np.floating)) and v_max == math.inf:
        return math.inf
    return number("v_max", v_max, positive=True)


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


def _size_error(n: int, what: str, got: int) -> str:
    return f"`state` must hold the {n} play states and the previous {what} ({n + 1} values); got {got}"


def _state_vector(state, n: int, what: str) -> np.ndarray:
    s = np.array(state, dtype=float).reshape(-1)
    if s.size != n + 1:
        raise ModelValidationError(_size_error(n, what, s.size))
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

    delay, creep : loop delay (s) and creep operators, as for :class:`~pihyst.model.ModifiedPI`;
        the rate is that of the delayed input.
    lag : the output lag after the hysteresis (:class:`~pihyst.model.Lag`, docs/output-lag.md), as
        for :class:`~pihyst.model.ModifiedPI`; the rate is the input's, not the lagged output's.

    The state of a run is the play states followed by the previous (delayed) input sample
    (``NaN`` before the first sample, so that ``v(0) = 0``), then the creep states and the
    delay history when present; see :meth:`initial_state`.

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
    _dc: np.ndarray = field(init=False, repr=False)  # diff(c), c_0 first (eq. 18)

    kind: ClassVar[str] = "rate-dependent-pi"
    _extra_base: ClassVar[int] = 1
    _run_kernel: ClassVar[Callable[..., Any]] = staticmethod(rate_kernels.rate_forward)
    _step_kernel: ClassVar[Callable[..., Any]] = staticmethod(rate_kernels.rate_forward_step)
    _fused_kernel: ClassVar[Callable[..., Any]] = staticmethod(rate_kernels.rate_forward_fused)

    def __post_init__(self) -> None:
        super().__post_init__()
        c = np.zeros(self.r.size) if self.c is None else as_vector("c", self.c)
        if c.size != self.r.size:
            raise ModelValidationError(
                f"`c` must hold one rate coefficient per play operator ({self.r.size}); got {c.size}"
            )
        object.__setattr__(self, "c", _frozen_array(c))
        object.__setattr__(self, "v_max", check_v_max(self.v_max))
        object.__setattr__(self, "_dc", _frozen_array(np.diff(c, prepend=0.0)))

    @property
    def weight_rates(self) -> np.ndarray:
        """``diff(c)`` (``c_0`` first): the play weights' change per unit of rate, ``w_h(v) = w + v
        diff(c)`` (eq. 18, eq. 17 differenced)."""
        return self._dc

    @classmethod
    def from_rate_independent(cls, model: ModifiedPI, c, *, v_max: float = math.inf):
        """The model whose zero-rate part is ``model`` and whose slopes move by ``c`` (eq. 17)."""
        return cls(
            r=model.r, w=model.w, y0=model.y0, d=model.d, ws=model.ws, dt=model.dt,
            x_offset=model.x_offset, z_offset=model.z_offset,
            input_unit=model.input_unit, output_unit=model.output_unit, c=c, v_max=v_max,
            delay=model.delay, creep=model.creep, lag=model.lag,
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
            delay=self.delay, creep=self.creep, lag=self.lag,
        )

    def rate_independent(self, v: float = 0.0) -> ModifiedPI:
        """Same as :meth:`at_rate`, at zero rate by default (the reference model of eq. 17)."""
        return self.at_rate(v)

    def input_rate(self, x) -> np.ndarray:
        """The rate this model sees on input ``x`` from rest: ``|x(k) - x(k-1)| / T``, ``v(0) = 0``.

        Clipped to ``[0, v_max]`` like the model itself. With a ``delay`` this is the rate of
        ``x`` itself, which the model sees ``delay`` seconds later: the rate an inverse needs for
        the command of the same sample.
        """
        x = as_signal(x)
        return rate_kernels.reference_rates(x, np.nan, self.dt, self.v_max)

    @property
    def rate_ends(self) -> list[float]:
        """``[0, v_max]`` (``[0]`` when ``v_max`` is infinite): eq. 17 is linear in the rate, so the
        slopes are extreme at these rates and conditioning is checked there."""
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
        g = self.creep_gain
        for v in self.rate_ends:
            W = self.slopes_at(v) + g if self.creep is not None else self.slopes_at(v)
            for i in _nonpositive(W):
                out.append(f"play slope W_h{i}(v = {v:g}) = {W[i]:.6g} is not positive")
            if self.creep is not None:
                out += [f"at v = {v:g}: {p}" for p in creep_only_problems(self.slopes_at(v), W)]
        if not np.isfinite(self.v_max):
            c = cast(np.ndarray, self.c)  # never None after __post_init__ (None means all zero)
            for i in np.flatnonzero(c < 0):
                out.append(
                    f"c_{i} = {c[i]:.6g} < 0 makes W_h{i}(v) negative at high rates and "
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
    def _base_initial(self) -> np.ndarray:
        """``y0`` followed by ``NaN`` (no previous input sample yet, so ``v(0) = 0``)."""
        return np.concatenate([self.y0, [np.nan]])

    def _plain_size_error(self, got: int) -> str:
        return _size_error(self.r.size, "input sample", got)

    def _check_base(self, s: np.ndarray) -> None:
        _state_vector(s, self.r.size, "input sample")

    def _kernel_args(self, s):
        return (self.r, self.w, self._dc, self.v_max, self.dt, s, self.d, self.ws,
                self.x_offset, self.z_offset)



@dataclass(frozen=True, eq=False)
class InverseRateDependentPI(DelayCreep):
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
    _Wg: np.ndarray = field(init=False, repr=False)  # W_hat + creep gain, for the fused kernel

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
            W_play = np.min([m.slopes_at(v) for v in m.rate_ends], axis=0)
            W = W_play + m.creep_gain
            if not np.any(W_play > 0):
                W = np.minimum(W, W_play)
            if not np.isfinite(m.v_max):
                W = np.where(cast(np.ndarray, m.c) < 0, -np.inf, W)  # c is set by __post_init__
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
        m = self.model
        object.__setattr__(self, "_Wg", _frozen_array(m.W_hat + m.creep_gain))
        self._setup_delay_creep(m.r.size + 1, inverse=True)

    @property
    def delay(self) -> float:
        """The forward model's loop delay (s): the desired trajectory is advanced by it."""
        return self.model.delay

    @property
    def creep(self):
        """The forward model's creep operators (solved exactly per sample), or None."""
        return self.model.creep

    @property
    def lag(self):
        """The forward model's output lag, inverted exactly per sample first (docs eq. L2), or None.

        Its inverse is a high-pass: noise on the desired trajectory reaches the command amplified
        by up to ``(1 + a) / (1 - a)`` at the Nyquist frequency (``a = exp(-dt / tau)``)."""
        return self.model.lag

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

    # -- running --------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The forward model's ``y0`` followed by ``NaN`` (no previous desired sample yet), then
        the creep states ``c0`` and, with a delay, ``NaN, NaN`` for the predictor's two previous
        desired samples (none yet)."""
        base = np.concatenate([self.model.y0, [np.nan]])
        if self._plain:
            return base
        return np.concatenate([base, self._tail_initial()])

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        n = self.model.r.size
        if self._plain:
            return _state_vector(state, n, "desired output")
        layout = self._layout
        s = np.array(state, dtype=float).reshape(-1)
        if s.size != layout.size:
            raise ModelValidationError(
                f"`state` must hold {layout.size} values (the {n} play states, the previous "
                f"advanced desired output, {layout.creep} creep states, {layout.predictor} predictor "
                f"history: from initial_state() or run()); got {s.size}"
            )
        _state_vector(s[: layout.base], n, "desired output")
        self._check_tail(s)
        return s

    @property
    def kernel_parameters(self) -> tuple:
        """``(r, W_hat, c, v_max, dt)``: the forward model's parameters that eq. 21 turns into the
        inverse's ``r'(k)``, ``w'(k)`` every sample (the compiled kernels' leading arguments)."""
        m = self.model
        return (m.r, m.W_hat, m.c, m.v_max, m.dt)

    @property
    def output_parameters(self) -> tuple:
        """``(d', w_s', z_offset, x_offset)``: the saturation inverse (eq. 13) and the offsets
        around eq. 21 (the compiled kernels' trailing arguments)."""
        return (self._d_inv, self._ws_inv, self.model.z_offset, self.model.x_offset)

    def run_into(self, z, v, mode, s, out, advance=True) -> None:
        """Low level: run ``z`` into ``out``, updating the full run state ``s`` in place.

        Nothing is checked: ``z``, ``v`` (rates, used when ``mode`` is ``MODE_RATE`` of
        :mod:`pihyst.rate._kernels`; ``MODE_DESIRED`` takes the desired trajectory's rate) and
        ``out`` are contiguous float64 arrays of one length, ``s`` a state from
        :meth:`initial_state` or :meth:`run`. For steppers; :meth:`run` is the checked form.
        """
        if self._plain:
            rate_kernels.rate_inverse(z, v, mode, *self.kernel_parameters, s, *self.output_parameters, out)
            return
        # One compiled pass: the predictor and the creep solve inside the kernel's loop.
        base, cs, ph, ls = self._fused_parts(s)
        r, W_hat, c, v_max, dt = self.kernel_parameters
        rate_kernels.rate_inverse_fused(
            z, v, mode, r, W_hat if self.model.creep is None else self._Wg, c, v_max, dt, base,
            *self.output_parameters, self._creep_a, self._creep_w, cs, ph, self._pred_q, bool(advance),
            self._lag_a, ls, out,
        )

    def run(self, z, state=None, *, rate=None, advance: bool = True, out=None,
            checked: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Invert a desired output signal from ``state``; return ``(x, state)``.

        ``rate``: ``None`` or ``"desired"`` for the desired trajectory's own rate (of the
        advanced trajectory when the model has a delay), or an array of rates (input units per
        second, one per sample, clipped to ``[0, v_max]``); see the class notes.
        ``advance=False`` skips the delay advance (the pure inverse); ``out``, ``checked`` as in
        :meth:`pihyst.model.ModifiedPI.run`. Chunked runs passing the state along equal one
        whole run.
        """
        z = as_checked(z, checked)
        s = self._state(state)
        mode = _rate_mode(rate)
        v = _rates("rate", rate, z.size) if mode == rate_kernels.MODE_RATE else np.zeros(z.size)
        out = out_array(out, z.size)
        self.run_into(z, v, mode, s, out, advance)
        return out, s

    def __call__(self, z, *, rate=None, advance: bool = True, out=None, checked: bool = False) -> np.ndarray:
        """Actuator input for a whole desired output signal, from the initial state."""
        return self.run(z, rate=rate, advance=advance, out=out, checked=checked)[0]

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

    __slots__ = ("_head", "_run", "_s", "_tail", "_work")

    def __init__(self, inverse: InverseRateDependentPI, state: np.ndarray):
        self._s = np.array(state, dtype=float)
        self._head = inverse.kernel_parameters
        self._tail = inverse.output_parameters
        self._run = None if inverse.is_plain else inverse.run_into
        self._work = np.empty((3, inverse.n_play))

    def step(self, z: float, rate=None) -> float:
        """Advance one sample; ``rate`` as in :meth:`InverseRateDependentPI.run` (a number)."""
        mode = _rate_mode(rate)
        v = 0.0
        if mode == rate_kernels.MODE_RATE:
            v = float(rate)
            if not (math.isfinite(v) and v >= 0):
                raise ModelValidationError(f"`rate` must be a finite number >= 0; got {rate!r}")
        if self._run is not None:
            out = np.empty(1)
            zz = np.array([float(z)])
            self._run(zz, np.array([v]), mode, self._s, out)
            return float(out[0])
        return rate_kernels.rate_inverse_step(float(z), v, mode, *self._head, self._s,
                                              *self._tail, self._work)

    @property
    def state(self) -> np.ndarray:
        """A copy of the current state (forward play states, previous desired output)."""
        return self._s.copy()


#: A step counts as a rest or a hold (the input not moving) when it is within this many standard
#: deviations of the noise of one step (:func:`record_rate`).
STILL_SIGMAS = 5.0


def record_rate(x, dt: float, *, skip: int = 0) -> float:
    """The constant rate of a sawtooth or triangle record (eq. 16), on its moving part.

    The median of ``|x(k) - x(k-1)| / T`` over the samples after ``skip`` where the input
    moves: rests and holds are left out. A step belongs to a rest or a hold when it is within
    :data:`STILL_SIGMAS` standard deviations of the input's noise, or exactly zero (to
    rounding: at most ``1e-12`` of the input's range). The noise is estimated from the median
    absolute second difference, ``sigma = median|x(k+1) - 2 x(k) + x(k-1)| / (0.6745 sqrt 6)``,
    which a ramp, a rest and a hold leave at the noise (a constant rate has no second
    difference) and the few reversals and fly-backs do not move; a step's noise is
    ``sqrt 2 sigma``. The median ignores the few samples at reversals and at a sawtooth's
    fly-back. A record that does not move after ``skip`` has rate 0.

    Examples
    --------
    >>> ramp = np.concatenate([np.zeros(300), np.tile(np.r_[np.arange(50), 50 - np.arange(50)], 2)])
    >>> record_rate(ramp, 1e-3)  # 300 samples of rest, then 1 unit per sample
    1000.0
    """
    x = as_signal(x)
    if isinstance(skip, bool) or int(skip) != skip or skip < 0:
        raise DataError(f"`skip` must be a non-negative number of samples; got {skip!r}")
    x = x[int(skip):]
    if x.size < 2:
        raise DataError(f"a rate record needs at least 2 samples after the skip; got {x.size}")
    steps = np.abs(np.diff(x))
    sigma = float(np.median(np.abs(np.diff(x, 2)))) / (0.6745 * math.sqrt(6.0)) if x.size > 2 else 0.0
    still = max(1e-12 * float(np.ptp(x)), STILL_SIGMAS * math.sqrt(2.0) * sigma)
    moving = steps[steps > still]
    return float(np.median(moving)) / dt if moving.size else 0.0
