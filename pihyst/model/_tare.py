"""Re-zeroing (tare): the gain and offset of a model's output fitted to a new run.

A model identified in one session meets another: the sensor's offset and gain drift, so the
measured output is close to ``g * model(x) + o`` with ``g`` near 1 and ``o`` a session offset.
:func:`tare` fits ``g`` and ``o`` by least squares over a
window of the new run; :func:`with_tare` gives the model with them applied, of any kind:

- a forward model (``ModifiedPI``, ``RateDependentPI``, eq. 9 and 19) outputs ``g * model(x) + o``;
- a controller (``InverseModifiedPI``, ``InverseRateDependentPI``, ``SingularityFreePI``,
  eq. 12, 20 and section 6) is the inverse of the tared forward model, ``x = inv((z - o) / g)``.

The arithmetic is exactly these two expressions, one rounding each, so a C header
(:func:`pihyst.files.export.export_c`) reproduces them bit for bit. A tare replaces a model's
tare, it never composes with it: each session is re-zeroed from the identified model.

Examples
--------
>>> from pihyst.model import ModifiedPI
>>> m = ModifiedPI(r=[0.0, 1.0], w=[0.8, 0.3], dt=0.01)
>>> x = 3 * np.sin(np.linspace(0, 6 * np.pi, 600))
>>> z = 1.02 * m(x) + 0.5
>>> t = tare(m, x, z, window=(0.0, 2.0))
>>> round(t.gain, 12), round(t.offset, 12)
(1.02, 0.5)
>>> bool(np.array_equal(with_tare(m, t)(x), t.gain * m(x) + t.offset))
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import DataError, ModelValidationError
from ..scoring import Score, score
from ..validate import number, signal

__all__ = ["Rezeroed", "Tare", "TaredModel", "TaredStepper", "forward_of", "is_controller", "rezero",
           "tare", "tare_of", "untared", "with_tare"]

#: Kinds whose input is the desired output and whose output is the actuator input.
CONTROLLER_KINDS = frozenset({"inverse-modified-pi", "inverse-rate-dependent-pi", "singularity-free-pi"})


@dataclass(frozen=True)
class Tare:
    """A re-zeroing of a model's output: ``z = gain * y + offset`` (gain 1, offset 0: none).

    ``gain`` is dimensionless and nonzero, ``offset`` in the forward model's output units.
    """

    gain: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        g = number("gain", self.gain)
        if g == 0.0:
            raise ModelValidationError("`gain` of a tare must be nonzero; got 0")
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "offset", number("offset", self.offset))

    @property
    def is_identity(self) -> bool:
        """True for gain 1 and offset 0."""
        return self.gain == 1.0 and self.offset == 0.0

    def forward(self, y):
        """``gain * y + offset``: a forward model's output re-zeroed."""
        return self.gain * y + self.offset

    def backward(self, z):
        """``(z - offset) / gain``: a desired output taken back to the model's own output."""
        return (z - self.offset) / self.gain

    def to_dict(self) -> dict:
        """The model file's ``"tare"`` block."""
        return {"gain": self.gain, "offset": self.offset}


def is_controller(model) -> bool:
    """True for a kind whose input is the desired output (an inverse or a controller)."""
    return untared(model).kind in CONTROLLER_KINDS


def untared(model):
    """The model without its tare (the model itself when it has none)."""
    return model.base if isinstance(model, TaredModel) else model


def tare_of(model) -> Tare:
    """The model's tare (the identity when it has none)."""
    return model.tare if isinstance(model, TaredModel) else Tare()


def forward_of(model):
    """The untared forward model of any kind (input x -> output), the one a tare is fitted on."""
    m = untared(model)
    if m.kind == "singularity-free-pi":
        return m.model
    return m.inverse() if m.kind in CONTROLLER_KINDS else m


def with_tare(model, tare: Tare | None) -> Any:
    """``model`` with ``tare`` applied (replacing any tare it had); ``None`` removes it."""
    base = untared(model)
    if tare is None:
        return base
    if not isinstance(tare, Tare):
        raise ModelValidationError(f"`tare` must be a Tare; got {type(tare).__name__}")
    return TaredModel(base, tare)


def _window(window, n: int, dt: float) -> slice:
    if isinstance(window, slice):
        start, stop, step = window.indices(n)
        if step != 1:
            raise DataError(f"the tare window must be a slice of consecutive samples; got step {step}")
    else:
        try:
            t0, t1 = (number("window start", window[0], nonneg=True, error=DataError),
                      number("window end", window[1], nonneg=True, error=DataError))
        except (TypeError, IndexError):
            raise DataError(
                f"the tare window must be (t0, t1) in seconds or a slice; got {window!r:.60}"
            ) from None
        if not t1 > t0:
            raise DataError(f"the tare window must end after it starts; got {t0:g} s to {t1:g} s")
        start, stop = round(t0 / dt), min(round(t1 / dt), n)
    if stop - start < 1:
        raise DataError(f"the tare window holds no sample of the {n}-sample record ({n * dt:g} s)")
    return slice(start, stop)


def tare(model, x, z, *, window, offset_only: bool = False) -> Tare:
    """The least-squares gain and offset of the model's output over a window of a measured run.

    Minimises ``sum_k (g y(k) + o - z(k))^2`` over the window, where ``y`` is the untared
    forward model (:func:`forward_of`) run on the whole input ``x`` from its initial state.

    Parameters
    ----------
    model : a model of any kind (its tare, if any, is ignored: the result replaces it).
    x : the actuator input of the run.
    z : the measured output of the run, one sample per input sample.
    window : ``(t0, t1)`` in seconds from the first sample (``[t0, t1)``, sample ``k`` at
        ``k * dt``), or a ``slice`` of sample indices.
    offset_only : keep ``g = 1`` and fit ``o`` alone (the mean of ``z - y`` over the window).

    Raises
    ------
    DataError
        Mismatched or non-finite signals, an empty window, or (gain fit) a window over which
        the model's output does not change.
    """
    fwd = forward_of(model)
    x = signal(x, name="the tare's input `x`", error=DataError)
    z = signal(z, name="the tare's measured output `z`", error=DataError)
    if x.shape != z.shape:
        raise DataError(f"`x` and `z` differ in length: {x.size} and {z.size}")
    w = _window(window, x.size, fwd.dt)
    y, zw = fwd(x)[w], z[w]
    if offset_only:
        return Tare(1.0, float(np.mean(zw - y)))
    ym, zm = float(np.mean(y)), float(np.mean(zw))
    dy = y - ym
    syy = float(dy @ dy)
    if w.stop - w.start < 2 or not syy > 1e-24 * max(1.0, ym * ym) * y.size:
        raise DataError("the model's output does not change over the tare window, so its gain cannot "
                        "be fitted: choose a window where the input moves, or fit the offset only")
    g = float(dy @ (zw - zm)) / syy
    return Tare(g, zm - g * ym)


class Rezeroed(NamedTuple):
    """:func:`rezero`'s result: the tare, the tared model and both scores after the window."""

    tare: Tare
    model: Any
    raw: Score
    tared: Score
    scored_from: int


def rezero(model, x, z, *, window, offset_only: bool = False) -> Rezeroed:
    """Fit a tare on ``window`` (:func:`tare`) and score the forward model from the window's end
    on, without and with it (rmse and max error in output units and % of the measured range)."""
    t = tare(model, x, z, window=window, offset_only=offset_only)
    fwd = forward_of(model)
    w = _window(window, len(x), fwd.dt)
    if w.stop >= len(x):
        raise DataError("the tare window reaches the end of the record: nothing is left to score after it")
    y = fwd(np.asarray(x, dtype=float))
    z = np.asarray(z, dtype=float)
    return Rezeroed(t, with_tare(model, t), score(z, y, skip=w.stop), score(z, t.forward(y), skip=w.stop),
                    w.stop)


@dataclass(frozen=True, eq=False)
class TaredModel:
    """A model of any kind with a :class:`Tare`: the same interface, the output re-zeroed.

    A forward base outputs ``tare.gain * base(x) + tare.offset``; a controller base (an inverse
    or the singularity-free controller) is driven by ``(z - tare.offset) / tare.gain``. Other
    attributes (``kind``, units, ``dt``, parameters, ``initial_state``) are the base's.
    """

    base: Any
    tare: Tare

    def __post_init__(self) -> None:
        if isinstance(self.base, TaredModel):
            raise ModelValidationError(
                "a tared model's base must be untared: use with_tare() to replace a tare"
            )
        if not isinstance(self.tare, Tare):
            raise ModelValidationError(f"`tare` must be a Tare; got {type(self.tare).__name__}")
        if not hasattr(self.base, "kind") or not hasattr(self.base, "run"):
            raise ModelValidationError(f"cannot tare a {type(self.base).__name__}: it is not a model")

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("base", "tare"):
            raise AttributeError(name)
        return getattr(self.base, name)

    @property
    def controller(self) -> bool:
        """True when the base's input is the desired output (the tare acts on the input)."""
        return self.base.kind in CONTROLLER_KINDS

    def run(self, x, state=None, **options) -> tuple[np.ndarray, np.ndarray]:
        """As the base's ``run`` (same options), with the tare applied; returns ``(output, state)``."""
        t = self.tare
        if self.controller:
            u = t.backward(signal(x, error=ModelValidationError))
            return self.base.run(u, state, **options)
        y, s = self.base.run(x, state, **options)
        if options.get("out") is not None:
            np.multiply(t.gain, y, out=y)
            np.add(y, t.offset, out=y)
            return y, s
        return t.forward(y), s

    def __call__(self, x, **options) -> np.ndarray:
        """Output for a whole signal from the initial state (options as the base's)."""
        return self.run(x, **options)[0]

    def step(self, x: float, state, **options) -> tuple[float, np.ndarray]:
        """One sample: ``(output, new_state)``; ``state`` is not modified."""
        st = self.stepper(state)
        y = st.step(x, **options)
        return y, st.state

    def stepper(self, state=None) -> TaredStepper:
        """A sample-by-sample evaluator whose tare can be set at start-up (:meth:`TaredStepper.set_tare`)."""
        inner = self.base.stepper(state) if hasattr(self.base, "stepper") else _RunStepper(self.base, state)
        return TaredStepper(inner, self.tare, controller=self.controller)

    def inverse(self, **options) -> TaredModel:
        """The inverse of the tared model: the base's inverse (or forward) with the same tare."""
        if self.base.kind == "singularity-free-pi":
            return TaredModel(self.base.model, self.tare)
        return TaredModel(self.base.inverse(**options), self.tare)

    def replace(self, **changes) -> TaredModel:
        """The base with some fields changed (``base.replace``), keeping the tare."""
        return TaredModel(self.base.replace(**changes), self.tare)


class _RunStepper:
    """Sample by sample through ``run`` and its returned state, for a kind without a stepper
    (the singularity-free controller: chunked runs equal one whole run)."""

    __slots__ = ("_model", "_s")

    def __init__(self, model, state):
        self._model = model
        self._s = model.run(np.zeros(0), state)[1]

    def step(self, x: float, **options) -> float:
        y, self._s = self._model.run(np.array([float(x)]), self._s, **options)
        return float(y[0])

    @property
    def state(self) -> np.ndarray:
        return self._s.copy()


class TaredStepper:
    """A base stepper with the tare applied per sample; the tare can be changed between samples."""

    __slots__ = ("_controller", "_g", "_inner", "_o")

    def __init__(self, inner, tare: Tare, *, controller: bool):
        self._inner = inner
        self._controller = controller
        self.set_tare(tare.gain, tare.offset)

    def set_tare(self, gain: float, offset: float) -> None:
        """Re-zero from the next sample on (validated as :class:`Tare`)."""
        t = Tare(gain, offset)
        self._g, self._o = t.gain, t.offset

    def step(self, x: float, *args, **options) -> float:
        """Advance one sample and return the output (extra arguments as the base stepper's)."""
        if self._controller:
            return self._inner.step((float(x) - self._o) / self._g, *args, **options)
        return self._g * self._inner.step(x, *args, **options) + self._o

    @property
    def state(self) -> np.ndarray:
        """A copy of the base stepper's state."""
        return self._inner.state
