"""The run state of a model with a loop delay and creep operators (docs/delay-and-creep.md).

Every model kind keeps its run state in one flat float64 array: the base state (play states;
for rate models followed by the previous sample), then the creep states, then the delay history
(forward models: the last inputs of the delay line), then the predictor history (inverses and
controllers: the two previous samples of the causal predictor). :class:`StateLayout` names the
sizes of these parts; :class:`DelayCreep`, the base of every model class (``ModifiedPI``,
``InverseModifiedPI``, ``RateDependentPI``, ``InverseRateDependentPI``, ``SingularityFreePI``),
owns them, with the creep constants and the delay line or predictor that act on the state's tail.
A model with ``delay = 0`` and no creep has the base state alone (:attr:`DelayCreep.is_plain`)
and runs its plain kernel, bit for bit as before these parameters existed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import ModelValidationError
from ..validate import signal as as_signal
from ._delay import PREDICTOR_HISTORY, delayed, history_length, predict_ahead, predictor_history, split_delay

if TYPE_CHECKING:
    from ._creep import Creep
    from ._lag import Lag

__all__ = [
    "DelayCreep", "StateLayout", "advance_predictor", "as_checked", "check_predictor_history", "out_array",
]


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class StateLayout(NamedTuple):
    """Sizes of the parts of a run state, in their order in the flat state array.

    Attributes
    ----------
    base : the model's own state (play states; rate models add the previous sample).
    creep : the creep states ``c_j`` (one per creep operator).
    history : the delay line's last inputs, oldest first (forward models with a delay).
    predictor : the predictor's two previous samples ``(k-2, k-1)`` (inverses with a delay).
    lag : the output lag's previous sample (models with a :class:`~pihyst.model.Lag`): the
        forward model's previous output ``z(k-1)``, the inverse's previous desired output; NaN
        before the first sample (docs/output-lag.md).
    """

    base: int
    creep: int = 0
    history: int = 0
    predictor: int = 0
    lag: int = 0

    @property
    def tail(self) -> int:
        """Number of values after the base state (creep, delay history, predictor and lag)."""
        return self.creep + self.history + self.predictor + self.lag

    @property
    def size(self) -> int:
        """Length of the whole state array."""
        return self.base + self.tail

    @property
    def creep_slice(self) -> slice:
        """Where the creep states sit in the state array."""
        return slice(self.base, self.base + self.creep)

    @property
    def history_slice(self) -> slice:
        """Where the delay history sits in the state array."""
        i = self.base + self.creep
        return slice(i, i + self.history)

    @property
    def predictor_slice(self) -> slice:
        """Where the predictor history sits in the state array."""
        i = self.base + self.creep + self.history
        return slice(i, i + self.predictor)

    @property
    def lag_slice(self) -> slice:
        """Where the output lag's previous sample sits in the state array (last)."""
        i = self.base + self.creep + self.history + self.predictor
        return slice(i, i + self.lag)


def check_predictor_history(h: np.ndarray) -> None:
    """Refuse a predictor history (``[z(k-2), z(k-1)]``) that is neither all finite nor all NaN."""
    if h.size and not (np.all(np.isnan(h)) or np.all(np.isfinite(h))):
        raise ModelValidationError(
            f"the predictor's two previous samples in `state` must be finite (or both NaN before the "
            f"first sample); got {h.tolist()}"
        )


def advance_predictor(x: np.ndarray, h: np.ndarray, delay: float, dt: float, advance: bool) -> np.ndarray:
    """``x`` advanced by :func:`pihyst.model.predict_ahead` from the history ``h`` (a state view:
    NaN before the first sample), which is then updated in place to the last two samples."""
    prev = None if np.isnan(h[0]) else h.copy()
    out = predict_ahead(x, delay, dt, prev) if advance else x
    if x.size:
        h[:] = predictor_history(x, prev)
    return out


def as_checked(x, checked: bool) -> np.ndarray:
    """``x`` itself when ``checked`` and it is a contiguous 1-D float64 array, else validated."""
    if (
        checked
        and isinstance(x, np.ndarray)
        and x.dtype == np.float64
        and x.ndim == 1
        and x.flags.c_contiguous
    ):
        return x
    return as_signal(x)


def out_array(out, n: int) -> np.ndarray:
    """A new output array, or ``out`` checked to be a writeable contiguous float64 array of ``n``."""
    if out is None:
        return np.empty(n)
    if not (
        isinstance(out, np.ndarray)
        and out.dtype == np.float64
        and out.shape == (n,)
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        shape = getattr(out, "shape", None)
        dtype = getattr(out, "dtype", type(out).__name__)
        raise ModelValidationError(
            f"`out` must be a writeable contiguous float64 array of shape ({n},); got shape {shape}, "
            f"dtype {dtype}"
        )
    return out


class DelayCreep:
    """The loop delay and creep part of a model: its state layout, creep constants and shifts.

    A subclass has ``delay`` (s), ``dt`` (s) and ``creep`` (:class:`~pihyst.model.Creep` or
    None) and calls :meth:`_setup_delay_creep` once they are validated. A forward model plays on
    the delayed input (:func:`pihyst.model.delayed`, its history kept in the state); an inverse
    advances its input by the causal predictor (:func:`pihyst.model.predict_ahead`, its two
    previous samples kept in the state).
    """

    __slots__ = ()

    if TYPE_CHECKING:
        # What every subclass provides, as a dataclass field or a property; read-only here so
        # that either may override it. Not executed: the subclasses' own definitions stand.
        @property
        def delay(self) -> float: ...

        @property
        def dt(self) -> float: ...

        @property
        def creep(self) -> Creep | None: ...

        @property
        def lag(self) -> Lag | None: ...

    # Set by :meth:`_setup_delay_creep` with ``object.__setattr__`` (annotations without values
    # create no class attribute, so ``__slots__ = ()`` still holds).
    _layout: StateLayout
    _plain: bool
    _creep_a: np.ndarray
    _creep_w: np.ndarray
    _delay_lag: int
    _delay_frac: float
    _pred_q: float
    _lag_a: float

    def _setup_delay_creep(self, base: int, *, inverse: bool) -> None:
        """Cache the state layout and the creep and lag constants on a freshly validated model."""
        creep = self.creep
        out_lag = getattr(self, "lag", None)  # kinds without an output lag have no such field
        layout = StateLayout(
            base=base,
            creep=0 if creep is None else creep.size,
            history=0 if inverse else history_length(self.delay, self.dt),
            predictor=PREDICTOR_HISTORY if (inverse and self.delay > 0) else 0,
            lag=0 if out_lag is None else 1,
        )
        lag, frac = split_delay(self.delay, self.dt) if layout.history else (0, 0.0)
        for name, v in (
            ("_layout", layout),
            ("_plain", self.delay == 0.0 and creep is None and out_lag is None),
            ("_creep_a", _frozen(creep.poles(self.dt) if creep is not None else [])),
            ("_creep_w", _frozen(creep.w if creep is not None else [])),
            # the fused kernels' delay line (L, f) and predictor (q = delay / T), as in delayed()
            # and predict_ahead()
            ("_delay_lag", lag),
            ("_delay_frac", frac),
            ("_pred_q", self.delay / self.dt if layout.predictor else 0.0),
            # the output lag's pole a = exp(-T / tau) (docs eq. L1); 0 without a lag
            ("_lag_a", 0.0 if out_lag is None else out_lag.pole(self.dt)),
        ):
            object.__setattr__(self, name, v)

    @property
    def state_layout(self) -> StateLayout:
        """Sizes of the base, creep, delay-history and predictor parts of the run state."""
        return self._layout

    @property
    def is_plain(self) -> bool:
        """True with ``delay = 0``, no creep and no output lag: the state is the base state alone."""
        return self._plain

    @property
    def history_length(self) -> int:
        """Number of past inputs the delay line keeps (0 for an inverse, which predicts instead)."""
        return self._layout.history

    @property
    def creep_poles(self) -> np.ndarray:
        """``a_j = exp(-dt / tau_j)`` of the creep operators (empty without creep)."""
        return self._creep_a

    @property
    def creep_weights(self) -> np.ndarray:
        """The creep weights ``w_cj`` (empty without creep)."""
        return self._creep_w

    def _tail_initial(self) -> np.ndarray:
        """Creep ``c0``, then NaN delay history, predictor history and lag sample (none yet)."""
        cs = self.creep.c0 if self.creep is not None else np.zeros(0)
        layout = self._layout
        return np.concatenate([cs, np.full(layout.history + layout.predictor + layout.lag, np.nan)])

    def _check_tail(self, s: np.ndarray) -> None:
        """Validate the creep, delay-history and predictor parts of a full state vector."""
        layout = self._layout
        cs = s[layout.creep_slice]
        if not np.all(np.isfinite(cs)):
            raise ModelValidationError(f"the creep states in `state` must be finite; got {cs.tolist()}")
        hist = s[layout.history_slice]
        if hist.size and not (np.all(np.isnan(hist)) or np.all(np.isfinite(hist))):
            raise ModelValidationError(
                f"the delay history in `state` must be all finite (or all NaN before the first sample); "
                f"got {hist.tolist()}"
            )
        check_predictor_history(s[layout.predictor_slice])
        ls = s[layout.lag_slice]
        if ls.size and np.isinf(ls[0]):
            raise ModelValidationError(
                f"the output lag's previous sample in `state` must be finite (or NaN before the first "
                f"sample); got {ls.tolist()}"
            )

    def _fused_parts(self, s: np.ndarray) -> tuple:
        """Views of a run state for the fused kernels: ``(base, creep states, history, lag)``, where
        the history is the delay line's (forward) or the predictor's (inverse; empty without a
        delay) and ``lag`` the output lag's previous sample (empty without a lag)."""
        layout = self._layout
        i = layout.base
        j = i + layout.creep
        k = layout.lag_slice.start
        return s[:i], s[i:j], s[j:k], s[k:]

    def _shifted_input(self, x: np.ndarray, s: np.ndarray, advance: bool) -> np.ndarray:
        """The reference path's kernel input: ``x`` delayed (forward) or advanced (inverse), as
        NumPy passes; updates ``s``'s tail. The models run the fused kernels instead, which are
        tested to equal this path followed by the reference kernels (tests/test_fused.py)."""
        layout = self._layout
        if layout.history:
            h = layout.history
            i = layout.history_slice.start
            hist = s[i : i + h]
            started = not np.isnan(hist[0])
            xin = delayed(x, self.delay, self.dt, hist if started else None)
            if x.size:
                past = hist if started else np.full(h, x[0])
                s[i : i + h] = np.concatenate([past, x])[-h:]
            return xin
        if layout.predictor:
            return advance_predictor(x, s[layout.predictor_slice], self.delay, self.dt, advance)
        return x
