"""The modified Prandtl-Ishlinskii model (eq. 9) and its analytic inverse (eq. 11-14).

A model is a frozen value: its parameters are validated once, in ``__post_init__``,
and variants are derived (:meth:`ModifiedPI.inverse`, :func:`dataclasses.replace`).
The play states are explicit, so a signal run whole, in chunks, or sample by sample
gives the same output.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..errors import IllConditionedError, ModelValidationError
from ..validate import number as as_number
from ..validate import sample_period, unit_label
from ..validate import vector as as_vector
from . import _kernels as kernels
from ._creep import Creep, check_creep, per_sample_gain
from ._delay import check_delay
from ._delay_state import DelayCreep, as_checked, out_array
from ._lag import Lag, check_lag
from ._operators import check_thresholds, cumulative_slopes, loading_curve

__all__ = [
    "InverseModifiedPI",
    "ModifiedPI",
    "Stepper",
    "invert_play",
    "invert_saturation",
]


def _frozen_array(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def invert_play(r, w, y0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse PI parameters ``(r', w', y0')`` by the chapter's eq. 13 (printed as (14)).

    ``w'_0 = 1/w_0``, ``w'_i = -w_i / (W_i W_{i-1})``, ``r'_i = sum_{j<=i} w_j (r_i - r_j)``,
    ``y'_0i = sum_{j<=i} w_j y_0i + sum_{j>i} w_j y_0j``. The formula is applied as printed;
    it is a true inverse only when every cumulative slope ``W_i`` is positive.

    Examples
    --------
    The chapter's worked example (section 6.1):

    >>> rp, wp, _ = invert_play([0, 1, 2, 3, 4, 5], [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], [0] * 6)
    >>> wp.round(4).tolist()
    [-5.0, -5.0, 20.0, -6.6667, -1.3333, -0.5714]
    >>> (rp.round(4) + 0.0).tolist()
    [0.0, -0.2, -0.3, -0.2, 0.1, 0.6]
    """
    r = np.asarray(r, dtype=float)
    w = np.asarray(w, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    W = np.cumsum(w)
    zero = np.flatnonzero(W == 0)
    if zero.size:
        i = int(zero[0])
        raise IllConditionedError(
            f"eq. 13 divides by the cumulative slope W_{i} = 0 (input interval starting at "
            f"{r[i]:g}); the inverse parameters do not exist even when forced. Use the "
            "singularity-free mapping or the exact inverse instead.",
            part="play",
            indices=zero,
            slopes=W[zero],
        )
    wp = np.empty_like(w)
    wp[0] = 1.0 / w[0]
    wp[1:] = -w[1:] / (W[1:] * W[:-1])
    # Linear in the number of thresholds: sum_{j<=i} w_j (r_i - r_j) = W_i r_i - sum_{j<=i} w_j r_j,
    # and the tail sums sum_{j>i} w_j y0_j are a reversed cumulative sum.
    rp = W * r - np.cumsum(w * r)
    rp[0] = 0.0  # w_0 (r_0 - r_0), exactly
    wy = w * y0
    tail = np.zeros_like(wy)
    tail[:-1] = np.cumsum(wy[::-1])[::-1][1:]
    y0p = W * y0 + tail
    return rp, wp, y0p


def invert_saturation(d, ws) -> tuple[np.ndarray, np.ndarray]:
    """Inverse saturation parameters ``(d', w_s')`` by eq. 13 (same form as the play part)."""
    dp, wsp, _ = invert_play(d, ws, np.zeros(len(d)))
    return dp, wsp


def _check_increasing(r: np.ndarray, d: np.ndarray) -> None:
    check_thresholds("r", r)
    check_thresholds("d", d)


def _nonpositive(W: np.ndarray) -> np.ndarray:
    return np.flatnonzero(~(W > 0))


def creep_only_problems(W_play: np.ndarray, W_inverse: np.ndarray) -> list[str]:
    """The play part never rises, and its inverse's slopes are positive only through the creep.

    The creep's per-sample gain ``g = sum_j w_cj (1 - a_j)`` may lift a falling first slope (a
    fast creep operator acts within the sample, docs/delay-and-creep.md), but when no play slope
    is positive (all play weights zero, say) the inverse would rest on ``g`` alone: about
    ``dt / tau`` of the creep weights, a division that commands thousands of times the input
    range for an ordinary target. Such a model is reported like one with non-positive slopes.
    """
    if np.any(W_play > 0) or not np.any(W_inverse > 0):
        return []
    return [
        f"no play slope is positive (W_h = {np.array2string(W_play[:4], precision=4)}"
        f"{'...' if W_play.size > 4 else ''}): the inverse would rest on the creep's per-sample gain "
        "alone and command inputs far outside the range"
    ]


@dataclass(frozen=True, eq=False)
class _TwoStage(DelayCreep):
    """Shared machinery of the forward and inverse models (fields, validation, running).

    ``delay`` (s) and ``creep`` (:class:`~pihyst.model.Creep`) follow docs/delay-and-creep.md:
    a forward model plays on the delayed input and adds the creep operators to the play output;
    an inverse advances its desired trajectory by the delay (causal predictor) and solves the
    creep exactly per sample. The run state is one flat array: the base state (play states, for
    rate models followed by the previous sample), then the creep states, then the delay history
    (forward), then the predictor's two previous desired samples ``z(k-2), z(k-1)`` (inverse,
    both NaN before the first sample); with ``delay = 0`` and no creep it is the base state alone.
    The sizes of these parts are :attr:`state_layout` (:class:`~pihyst.model.StateLayout`).
    """

    r: np.ndarray
    w: np.ndarray
    y0: np.ndarray | None = None
    d: np.ndarray = field(default_factory=lambda: np.zeros(1))
    ws: np.ndarray = field(default_factory=lambda: np.ones(1))
    dt: float = 1e-3
    x_offset: float = 0.0
    z_offset: float = 0.0
    input_unit: str = "um"
    output_unit: str = "um"
    delay: float = 0.0
    creep: Creep | None = None
    lag: Lag | None = None

    kind: ClassVar[str] = ""
    _is_inverse: ClassVar[bool] = False
    _extra_base: ClassVar[int] = 0
    # The compiled kernels, as static methods so that ``self._run_kernel(...)`` does not bind:
    # the plain kernel, its one-sample form, and the fused kernel (delay and creep in one pass).
    # Declared here, set by each concrete model class (this base has none).
    _run_kernel: ClassVar[Callable[..., Any]]
    _step_kernel: ClassVar[Callable[..., Any]]
    _fused_kernel: ClassVar[Callable[..., Any]]

    def __post_init__(self) -> None:
        r = as_vector("r", self.r)
        w = as_vector("w", self.w)
        y0 = np.zeros_like(r) if self.y0 is None else as_vector("y0", self.y0)
        d = as_vector("d", self.d)
        ws = as_vector("ws", self.ws)
        if not (w.size == r.size == y0.size):
            raise ModelValidationError(
                "play `r`, `w` and `y0` must have the same length; got "
                f"{r.size}, {w.size} and {y0.size}"
            )
        if d.size != ws.size:
            raise ModelValidationError(
                f"saturation `d` and `ws` must have the same length; got {d.size} and {ws.size}"
            )
        self._check_thresholds(r, d)
        for name in ("x_offset", "z_offset"):
            object.__setattr__(self, name, as_number(name, getattr(self, name)))
        object.__setattr__(self, "dt", sample_period(self.dt))
        for name in ("input_unit", "output_unit"):
            unit_label(name, getattr(self, name))
        for name, v in (("r", r), ("w", w), ("y0", y0), ("d", d), ("ws", ws)):
            object.__setattr__(self, name, _frozen_array(v))
        object.__setattr__(self, "delay", check_delay(self.delay, self.dt))
        object.__setattr__(self, "creep", check_creep(self.creep))
        object.__setattr__(self, "lag", check_lag(self.lag))
        self._setup_delay_creep(self.r.size + self._extra_base, inverse=self._is_inverse)

    def _check_thresholds(self, r: np.ndarray, d: np.ndarray) -> None:
        _check_increasing(r, d)

    # -- sizes and slopes -------------------------------------------------------------------
    @property
    def n_play(self) -> int:
        """Number of play operators (the chapter's ``n + 1``)."""
        return int(self.r.size)

    @property
    def n_deadzone(self) -> int:
        """Number of dead-zone operators, the identity term included (the chapter's ``m + 1``)."""
        return int(self.d.size)

    @property
    def slopes(self) -> np.ndarray:
        """Cumulative play slopes ``W_hi`` (eq. 6)."""
        return cumulative_slopes(self.w)

    @property
    def saturation_slopes(self) -> np.ndarray:
        """Cumulative saturation slopes ``W_si``."""
        return cumulative_slopes(self.ws)

    @property
    def creep_gain(self) -> float:
        """``g = sum_j w_cj (1 - a_j)``, what the creep adds to the first play slope within a sample."""
        return per_sample_gain(self.creep, self.dt)

    @property
    def is_well_conditioned(self) -> bool:
        """True when every play and saturation slope is positive, so eq. 13 is exact."""
        return bool(np.all(self.slopes > 0) and np.all(self.saturation_slopes > 0))

    # -- running ------------------------------------------------------------------------------
    def _base_initial(self) -> np.ndarray:
        return np.array(self.y0, dtype=float)

    def _check_base(self, s: np.ndarray) -> None:
        if not np.all(np.isfinite(s)):
            raise ModelValidationError(f"`state` must be finite; got {s.tolist()}")

    def initial_state(self) -> np.ndarray:
        """The state before the first sample: ``y0`` (then creep ``c0``, NaN delay history, NaN
        predictor history when the model has creep or a delay; see the class notes)."""
        base = self._base_initial()
        if self._plain:
            return base
        return np.concatenate([base, self._tail_initial()])

    def _kernel_args(self, s: np.ndarray) -> tuple:
        raise NotImplementedError

    def run(self, x, state=None, *, out=None, checked: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Run a signal from ``state`` (default: the initial state); return ``(output, state)``.

        Running a signal in chunks, passing each returned state to the next call, gives
        exactly the output of one call on the whole signal. ``out``: a preallocated float64
        array of the signal's length to write into. ``checked=True``: ``x`` is already a
        validated contiguous 1-D float64 array of finite samples (the finiteness scan is
        skipped; anything else is validated as usual).
        """
        x = as_checked(x, checked)
        s = self._state(state)
        out = out_array(out, x.size)
        self.run_into(x, s, out)
        return out, s

    def __call__(self, x, *, out=None, checked: bool = False) -> np.ndarray:
        """Output for a whole 1-D signal, from the initial state (``out``, ``checked`` as in :meth:`run`)."""
        return self.run(x, out=out, checked=checked)[0]

    def run_into(self, x: np.ndarray, state: np.ndarray, out: np.ndarray, *, advance: bool = True) -> None:
        """Low level: run ``x`` into ``out``, updating the full run ``state`` in place.

        Nothing is checked: ``x`` and ``out`` are contiguous float64 arrays of one length and
        ``state`` a float64 array of :attr:`state_layout` ``.size`` (from :meth:`initial_state` or
        :meth:`run`). For steppers and real-time loops; :meth:`run` is the checked form.
        ``advance`` as in :meth:`InverseModifiedPI.run` (a forward model has no predictor).
        """
        if self._plain:
            self._run_kernel(x, *self._kernel_args(state), out)
            return
        self._run_delay_creep(x, state, out, advance)

    def _run_delay_creep(self, x: np.ndarray, s: np.ndarray, out: np.ndarray, advance: bool) -> None:
        """One compiled pass: the delay line (forward) or causal predictor (inverse), the creep
        states and the output lag inside the kernel's loop (the fused kernels of
        :mod:`pihyst.model._kernels`)."""
        base, cs, hist, ls = self._fused_parts(s)
        shift: tuple[np.ndarray, float, bool] | tuple[np.ndarray, int, float]  # predictor or delay line
        if self._is_inverse:
            shift = (hist, self._pred_q, bool(advance))
        else:
            if hist.size and np.may_share_memory(x, out):
                x = x.copy()  # the delay line reads past inputs after their outputs are written
            shift = (hist, self._delay_lag, self._delay_frac)
        self._fused_kernel(x, *self._kernel_args(base), self._creep_a, self._creep_w, cs, *shift,
                           self._lag_a, ls, out)

    def compiled_step(self, state: np.ndarray) -> tuple | None:
        """Low level: ``(kernel, args)`` with ``kernel(x, *args)`` the output of one sample.

        ``args`` hold ``state`` (a float64 run state, updated in place by every call). None when
        the model has a delay or creep: step those with :meth:`run_into` on one-sample arrays.
        """
        if not self._plain:
            return None
        return self._step_kernel, self._kernel_args(state)

    def step(self, x: float, state) -> tuple[float, np.ndarray]:
        """One sample: return ``(output, new_state)``; ``state`` is not modified."""
        s = self._state(state)
        if self._plain:
            return float(self._step_kernel(float(x), *self._kernel_args(s))), s
        out = np.empty(1)
        self.run_into(np.array([float(x)]), s, out)
        return float(out[0]), s

    def stepper(self, state=None) -> Stepper:
        """A sample-by-sample evaluator for real-time loops (keeps its own state copy)."""
        return Stepper(self, self._state(state))

    def _plain_size_error(self, got: int) -> str:
        return f"`state` must hold one value per play operator ({self.r.size}); got {got}"

    def _state_size_error(self, got: int) -> str:
        layout = self._layout
        if self._plain:
            return self._plain_size_error(got)
        return (
            f"`state` must hold {layout.size} values (base {layout.base}, creep {layout.creep}, delay "
            f"history {layout.history}, predictor {layout.predictor}: from initial_state() or run()); "
            f"got {got}"
        )

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        s = np.array(state, dtype=float).reshape(-1)
        if s.size != self._layout.size:
            raise ModelValidationError(self._state_size_error(s.size))
        self._check_base(s[: self._layout.base])
        self._check_tail(s)
        return s

    def replace(self, **changes) -> _TwoStage:
        """A copy with some fields changed (validated like a new model)."""
        return dataclasses.replace(self, **changes)


class Stepper:
    """Sample-by-sample evaluation with the play state carried along (for 1 kHz loops)."""

    __slots__ = ("_args", "_buf", "_out", "_run", "_s", "_step")

    def __init__(self, model: _TwoStage, state: np.ndarray):
        self._s = np.array(state, dtype=float)
        self._run = model.run_into
        self._step, self._args = model.compiled_step(self._s) or (None, None)
        self._buf = np.empty(1)
        self._out = np.empty(1)

    def step(self, x: float) -> float:
        """Advance one sample and return the output."""
        if self._step is not None:
            return self._step(x, *self._args)
        self._buf[0] = x
        self._run(self._buf, self._s, self._out)
        return float(self._out[0])

    @property
    def state(self) -> np.ndarray:
        """A copy of the current state."""
        return self._s.copy()


@dataclass(frozen=True, eq=False)
class ModifiedPI(_TwoStage):
    """Modified PI model ``z = w_s^T S_d[w_h^T H_r[x - x_offset, y0]] + z_offset`` (eq. 9).

    Parameters
    ----------
    r, w, y0 : play thresholds (``0 = r_0 < ... < r_n``), weights ``w_h`` and initial states.
    d, ws : dead-zone thresholds (``0 = d_0 < ... < d_m``) and weights ``w_s``; the default
        ``d = [0], ws = [1]`` is the classical PI model.
    dt : sample period in seconds. x_offset, z_offset : input and output offsets.
    input_unit, output_unit : unit labels of x and z.
    delay : pure loop delay in seconds (fractional; default 0): the plays act on
        ``x(t - delay)`` (:func:`pihyst.model.delayed`, linear interpolation between samples,
        the input held at its first value before the record).
    creep : :class:`pihyst.model.Creep` or None: low-pass creep operators of the delayed input
        (less ``x_offset``), weighted into the play output before the saturation.
    lag : :class:`pihyst.model.Lag` or None: a first-order output lag with unit DC gain after
        the hysteresis (and ``z_offset``), ``z(k) = a z(k-1) + (1 - a) y(k)``, ``a = exp(-dt /
        tau)`` (docs/output-lag.md, eq. L1).

    The run state is the play states, then the creep states, then the last delay-history
    samples (NaN before the first sample), then the lag's previous output (NaN before the first
    sample); see :meth:`initial_state`.

    Examples
    --------
    >>> m = ModifiedPI(r=[0.0, 1.0], w=[0.6, 0.4])
    >>> m([0.0, 2.0, 1.0]).round(3).tolist()
    [0.0, 1.6, 1.0]
    >>> np.allclose(m.inverse()(m([0.0, 2.0, 1.0])), [0.0, 2.0, 1.0])
    True
    """

    kind: ClassVar[str] = "modified-pi"
    _extra_base: ClassVar[int] = 0
    _run_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.forward)
    _step_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.forward_step)
    _fused_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.forward_fused)

    def _kernel_args(self, s):
        return (self.r, self.w, s, self.d, self.ws, self.x_offset, self.z_offset)

    @classmethod
    def classical(cls, r, w, **kw) -> ModifiedPI:
        """Classical PI model (no dead-zone operators)."""
        return cls(r=r, w=w, **kw)

    def loading_curve(self, u) -> np.ndarray:
        """Initial loading curve ``phi`` of the play part (eq. 5)."""
        return loading_curve(u, self.r, self.w)

    def conditioning_problems(self) -> list[str]:
        """Plain-language reasons why eq. 13 is not a true inverse (empty when it is)."""
        out = []
        W = self._inverse_slopes()
        extra = "" if self.creep is None else f" (with the creep's per-sample gain g = {self.creep_gain:.6g})"
        for i in _nonpositive(W):
            hi = f"{self.r[i + 1]:g}" if i + 1 < self.r.size else "the end of the input range"
            sign = "zero" if W[i] == 0 else "negative"
            out.append(
                f"play slope W_h{i}{extra} = {W[i]:.6g} is {sign} on input interval [{self.r[i]:g}, "
                f"{hi}): the output does not rise with the input there"
            )
        out += creep_only_problems(self.slopes, W)
        Ws = self.saturation_slopes
        for i in _nonpositive(Ws):
            out.append(
                f"saturation slope W_s{i} = {Ws[i]:.6g} is not positive from y = {self.d[i]:g}: "
                "the saturation is not monotone there"
            )
        return out

    def inverse(self, *, force: bool = False) -> InverseModifiedPI:
        """Analytic inverse (eq. 11-14), with the initial states ``y0'`` and saturation inverse.

        Raises
        ------
        IllConditionedError
            When a cumulative slope is zero or negative: eq. 13 then gives parameters whose
            model is not an inverse (chapter Fig. 17). ``force=True`` returns those
            parameters anyway (marked ``forced``), for teaching; a zero slope cannot be forced.
        """
        problems = self.conditioning_problems()
        if problems and not force:
            Wp = self._inverse_slopes()
            if not np.any(self.slopes > 0):
                Wp = np.minimum(Wp, self.slopes)
            W = np.concatenate([Wp, self.saturation_slopes])
            bad = _nonpositive(W)
            raise IllConditionedError(
                "the model is ill-conditioned, so its analytic inverse (eq. 13) is not an "
                "inverse: " + "; ".join(problems) + ". Pass force=True (CLI: --force) for the eq. "
                "13 parameters anyway, or use the singularity-free mapping.",
                part="play" if np.any(~(Wp > 0)) else "saturation",
                indices=bad,
                slopes=W[bad],
            )
        rp, wp, y0p = invert_play(self.r, self._inverse_weights(), self.y0)
        dp, wsp = invert_saturation(self.d, self.ws)
        return InverseModifiedPI(
            r=rp, w=wp, y0=y0p, d=dp, ws=wsp, dt=self.dt,
            x_offset=self.x_offset, z_offset=self.z_offset,
            input_unit=self.output_unit, output_unit=self.input_unit,
            delay=self.delay, creep=self.creep, lag=self.lag, forced=bool(problems),
        )

    def _inverse_weights(self) -> np.ndarray:
        """The play weights ``PI'`` inverted by eq. 13: ``w`` with the creep gain ``g`` on ``w_0``."""
        if self.creep is None:
            return self.w
        w = np.array(self.w)
        w[0] += self.creep_gain
        return w

    def _inverse_slopes(self) -> np.ndarray:
        return self.slopes if self.creep is None else cumulative_slopes(self._inverse_weights())


@dataclass(frozen=True, eq=False)
class InverseModifiedPI(_TwoStage):
    """Inverse modified PI ``x = w_h'^T H_r'[w_s'^T S_d'[z - z_offset], y0'] + x_offset`` (eq. 12).

    Its input is the desired output z, its output the actuator input x. Made by
    :meth:`ModifiedPI.inverse`. ``forced`` marks eq. 13 parameters of an ill-conditioned model,
    whose thresholds need not be increasing and whose output is not an inverse.

    With a ``delay`` the desired trajectory is first advanced by it, causally
    (:func:`pihyst.model.predict_ahead`; ``advance=False`` in :meth:`run` skips that). With a
    ``creep`` (the forward model's operators) ``r, w, y0`` are eq. 13 of the play part whose
    first weight carries the creep gain ``g``, and each sample is solved exactly:
    ``u(k) = PI'^{-1}[y_d(k) - sum_j w_cj a_j c_j(k-1)]``, then ``c_j(k)`` advances with ``u(k)``.
    With a ``lag`` (the forward model's output lag) the desired trajectory is first taken back
    through it, exactly and causally: ``y(k) = (z(k) - a z(k-1)) / (1 - a)`` (docs/output-lag.md,
    eq. L2; no future sample is needed), then advanced by the delay. That inverse is a high-pass:
    noise on ``z`` reaches the command amplified by up to ``(1 + a) / (1 - a)`` at the Nyquist
    frequency, ``sqrt(1 + a^2) / (1 - a)`` rms for white noise (:func:`pihyst.model.lag_noise_gain`).
    The run state is the inverse play states, the creep states, then the predictor's two previous
    (de-lagged) desired samples ``z(k-2), z(k-1)``, oldest first (both NaN before the first
    sample), then the lag's previous desired sample (NaN before the first sample).
    """

    forced: bool = False

    kind: ClassVar[str] = "inverse-modified-pi"
    _is_inverse: ClassVar[bool] = True
    _extra_base: ClassVar[int] = 0
    _run_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.inverse)
    _step_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.inverse_step)
    _fused_kernel: ClassVar[Callable[..., Any]] = staticmethod(kernels.inverse_fused)

    def _check_thresholds(self, r, d) -> None:
        if not self.forced:
            _check_increasing(r, d)

    def _kernel_args(self, s):
        return (self.r, self.w, s, self.d, self.ws, self.z_offset, self.x_offset)

    def run(self, z, state=None, *, advance: bool = True, out=None,
            checked: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Invert a desired output signal from ``state``; return ``(x, state)``.

        ``advance=False`` drives the pure inverse with ``z`` itself (no delay compensation);
        ``out`` and ``checked`` as in :meth:`ModifiedPI.run`. Chunked runs equal one whole run.
        """
        z = as_checked(z, checked)
        s = self._state(state)
        out = out_array(out, z.size)
        self.run_into(z, s, out, advance=advance)
        return out, s

    def __call__(self, z, *, advance: bool = True, out=None, checked: bool = False) -> np.ndarray:
        """Actuator input for a whole desired output signal, from the initial state."""
        return self.run(z, advance=advance, out=out, checked=checked)[0]

    def inverse(self, *, force: bool = False) -> ModifiedPI:
        """The forward model back (eq. 13 is its own inverse), with the same delay and creep."""
        if self.forced:
            raise IllConditionedError(
                "this inverse was forced from an ill-conditioned model; its inverse is not the "
                "original model. Keep the original model file instead."
            )
        rp, wp, y0p = invert_play(self.r, self.w, self.y0)
        if self.creep is not None:
            wp = np.array(wp)
            wp[0] -= self.creep_gain
        dp, wsp = invert_saturation(self.d, self.ws)
        return ModifiedPI(
            r=rp, w=wp, y0=y0p, d=dp, ws=wsp, dt=self.dt,
            x_offset=self.x_offset, z_offset=self.z_offset,
            input_unit=self.output_unit, output_unit=self.input_unit,
            delay=self.delay, creep=self.creep, lag=self.lag,
        )
