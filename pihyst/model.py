"""The modified Prandtl-Ishlinskii model (eq. 9) and its analytic inverse (eq. 11-14).

A model is a frozen value: its parameters are validated once, in ``__post_init__``,
and variants are derived (:meth:`ModifiedPI.inverse`, :func:`dataclasses.replace`).
The play states are explicit, so a signal run whole, in chunks, or sample by sample
gives the same output.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from . import kernels
from .errors import IllConditionedError, ModelValidationError
from .operators import check_thresholds, cumulative_slopes, loading_curve
from .validate import signal as as_signal
from .validate import vector as as_vector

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


def _nonpositive(W: np.ndarray) -> np.ndarray:
    return np.flatnonzero(~(W > 0))


@dataclass(frozen=True, eq=False)
class _TwoStage:
    """Shared machinery of the forward and inverse models (fields, validation, running)."""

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

    kind: ClassVar[str] = ""
    _run_kernel: ClassVar = None
    _step_kernel: ClassVar = None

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
        for name in ("dt", "x_offset", "z_offset"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
                raise ModelValidationError(f"`{name}` must be a finite number; got {v!r}")
        if not self.dt > 0:
            raise ModelValidationError(f"`dt` must be positive; got {self.dt}")
        for name in ("input_unit", "output_unit"):
            if not isinstance(getattr(self, name), str):
                raise ModelValidationError(f"`{name}` must be a string; got {getattr(self, name)!r}")
        for name, v in (("r", r), ("w", w), ("y0", y0), ("d", d), ("ws", ws)):
            object.__setattr__(self, name, _frozen_array(v))
        for name in ("dt", "x_offset", "z_offset"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def _check_thresholds(self, r: np.ndarray, d: np.ndarray) -> None:
        check_thresholds("r", r)
        check_thresholds("d", d)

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
    def is_well_conditioned(self) -> bool:
        """True when every play and saturation slope is positive, so eq. 13 is exact."""
        return bool(np.all(self.slopes > 0) and np.all(self.saturation_slopes > 0))

    # -- running ------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The play states before the first sample (a fresh copy of ``y0``)."""
        return np.array(self.y0, dtype=float)

    def _kernel_args(self) -> tuple:
        raise NotImplementedError

    def run(self, x, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Run a signal from ``state`` (default: the initial state); return ``(output, state)``.

        Running a signal in chunks, passing each returned state to the next call, gives
        exactly the output of one call on the whole signal.
        """
        x = as_signal(x)
        s = self._state(state)
        out = np.empty_like(x)
        type(self)._run_kernel(x, *self._kernel_args(s), out)
        return out, s

    def __call__(self, x) -> np.ndarray:
        """Output for a whole 1-D signal, from the initial state."""
        return self.run(x)[0]

    def step(self, x: float, state) -> tuple[float, np.ndarray]:
        """One sample: return ``(output, new_state)``; ``state`` is not modified."""
        s = self._state(state)
        return float(type(self)._step_kernel(float(x), *self._kernel_args(s))), s

    def stepper(self, state=None) -> Stepper:
        """A sample-by-sample evaluator for real-time loops (keeps its own state copy)."""
        return Stepper(self, self._state(state))

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        s = np.array(state, dtype=float).reshape(-1)
        if s.size != self.r.size:
            raise ModelValidationError(
                f"`state` must hold one value per play operator ({self.r.size}); got {s.size}"
            )
        if not np.all(np.isfinite(s)):
            raise ModelValidationError(f"`state` must be finite; got {s.tolist()}")
        return s

    def replace(self, **changes) -> _TwoStage:
        """A copy with some fields changed (validated like a new model)."""
        return dataclasses.replace(self, **changes)


class Stepper:
    """Sample-by-sample evaluation with the play state carried along (for 1 kHz loops)."""

    __slots__ = ("_args", "_s", "_step")

    def __init__(self, model: _TwoStage, state: np.ndarray):
        self._s = np.array(state, dtype=float)
        self._step = type(model)._step_kernel
        self._args = model._kernel_args(self._s)

    def step(self, x: float) -> float:
        """Advance one sample and return the output."""
        return self._step(x, *self._args)

    @property
    def state(self) -> np.ndarray:
        """A copy of the current play states."""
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

    Examples
    --------
    >>> m = ModifiedPI(r=[0.0, 1.0], w=[0.6, 0.4])
    >>> m([0.0, 2.0, 1.0]).round(3).tolist()
    [0.0, 1.6, 1.0]
    >>> np.allclose(m.inverse()(m([0.0, 2.0, 1.0])), [0.0, 2.0, 1.0])
    True
    """

    kind: ClassVar[str] = "modified-pi"
    _run_kernel: ClassVar = kernels.forward
    _step_kernel: ClassVar = kernels.forward_step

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
        W = self.slopes
        for i in _nonpositive(W):
            hi = f"{self.r[i + 1]:g}" if i + 1 < self.r.size else "the end of the input range"
            sign = "zero" if W[i] == 0 else "negative"
            out.append(
                f"play slope W_h{i} = {W[i]:.6g} is {sign} on input interval [{self.r[i]:g}, {hi}): "
                "the output does not rise with the input there"
            )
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
            W = np.concatenate([self.slopes, self.saturation_slopes])
            bad = _nonpositive(W)
            raise IllConditionedError(
                "the model is ill-conditioned, so its analytic inverse (eq. 13) is not an "
                "inverse: " + "; ".join(problems) + ". Pass force=True (CLI: --force) for the eq. "
                "13 parameters anyway, or use the singularity-free mapping.",
                part="play" if np.any(self.slopes <= 0) else "saturation",
                indices=bad,
                slopes=W[bad],
            )
        rp, wp, y0p = invert_play(self.r, self.w, self.y0)
        dp, wsp = invert_saturation(self.d, self.ws)
        return InverseModifiedPI(
            r=rp, w=wp, y0=y0p, d=dp, ws=wsp, dt=self.dt,
            x_offset=self.x_offset, z_offset=self.z_offset,
            input_unit=self.output_unit, output_unit=self.input_unit,
            forced=bool(problems),
        )


@dataclass(frozen=True, eq=False)
class InverseModifiedPI(_TwoStage):
    """Inverse modified PI ``x = w_h'^T H_r'[w_s'^T S_d'[z - z_offset], y0'] + x_offset`` (eq. 12).

    Its input is the desired output z, its output the actuator input x. Made by
    :meth:`ModifiedPI.inverse`. ``forced`` marks eq. 13 parameters of an ill-conditioned model,
    whose thresholds need not be increasing and whose output is not an inverse.
    """

    forced: bool = False

    kind: ClassVar[str] = "inverse-modified-pi"
    _run_kernel: ClassVar = kernels.inverse
    _step_kernel: ClassVar = kernels.inverse_step

    def _check_thresholds(self, r, d) -> None:
        if not self.forced:
            super()._check_thresholds(r, d)

    def _kernel_args(self, s):
        return (self.r, self.w, s, self.d, self.ws, self.z_offset, self.x_offset)

    def inverse(self, *, force: bool = False) -> ModifiedPI:
        """The forward model back (eq. 13 is its own inverse)."""
        if self.forced:
            raise IllConditionedError(
                "this inverse was forced from an ill-conditioned model; its inverse is not the "
                "original model. Keep the original model file instead."
            )
        rp, wp, y0p = invert_play(self.r, self.w, self.y0)
        dp, wsp = invert_saturation(self.d, self.ws)
        return ModifiedPI(
            r=rp, w=wp, y0=y0p, d=dp, ws=wsp, dt=self.dt,
            x_offset=self.x_offset, z_offset=self.z_offset,
            input_unit=self.output_unit, output_unit=self.input_unit,
        )
