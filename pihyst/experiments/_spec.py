"""Experiment specifications: frozen values naming everything that decides an experiment's numbers.

:class:`ExperimentSpec` (with its :class:`IdentificationSpec` and :class:`RateIdentificationSpec`)
is validated when built; :meth:`ExperimentSpec.to_dict` and :func:`spec_from_dict` convert it to
and from plain JSON-able dicts, and a malformed dict raises :class:`~pihyst.errors.ExperimentError`
naming the bad field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..actuator._simulator import ActuatorParams
from ..errors import ExperimentError, PihystError
from ..model._delay import PREDICTORS
from ..validate import integer, number
from . import _controllers as _ctl
from ._trajectories import (
    SIGNALS,
    InnerLoops,
    Sine,
    Sweep,
    Triangle,
    build_trajectory,
    signal_from_dict,
    signal_to_dict,
)

__all__ = [
    "KINDS",
    "PROTOCOLS",
    "ExperimentSpec",
    "IdentificationSpec",
    "RateIdentificationSpec",
    "identification_trajectory",
    "inner_loop_signals",
    "spec_from_dict",
]

PROTOCOLS = ("steady", "from-rest")
KINDS = ("tracking", "identification", "rate-identification")

_finite = functools.partial(number, error=ExperimentError)


def _check_delay(value):
    """``None`` (no delay, the chapter's model), ``"auto"`` (estimated from the record) or seconds."""
    if value is None or value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExperimentError(f'`delay` must be None, "auto" or seconds >= 0; got {value!r}')
    return _finite("delay", value, nonneg=True)


def _check_creep(value):
    """``None`` (no creep operators), ``"auto"`` (:func:`pihyst.fit`'s rule) or time constants (s)."""
    if value is None or value == "auto":
        return value
    if isinstance(value, (str, bytes, bool)) or not isinstance(value, (list, tuple)) or not value:
        raise ExperimentError(f'`creep` must be None, "auto" or a list of time constants (s); got {value!r}')
    return tuple(_finite("creep", v, positive=True) for v in value)


def _check_flag(name: str, value) -> bool:
    if not isinstance(value, bool):
        raise ExperimentError(f"`{name}` must be true or false; got {value!r}")
    return value


def inner_loop_signals(
    major_hz: float, pp_um: float, mean_um: float, *, major_cycles: int, duration_s: float
) -> tuple[InnerLoops, ...]:
    """The two inner-loop records (entered from above and from below) of an identification."""
    return tuple(
        InnerLoops(
            entry,
            major_hz=major_hz,
            pp_um=pp_um,
            mean_um=mean_um,
            major_cycles=major_cycles,
            duration_s=duration_s,
        )
        for entry in ("above", "below")
    )


@dataclass(frozen=True)
class IdentificationSpec:
    """How the rate-independent model is identified (chapter section 5: 10 Hz, 12.5 um p-p).

    The proportional controller drives ``signal``; after ``lead_in_s`` (plus the ramp) the next
    ``duration_s`` are fitted by :func:`pihyst.fit` with ``x_um = volts * nominal gain``.
    The default amplitude has a 4 % margin over the 12.5 um p-p that is tracked.
    ``initial_state`` is :func:`pihyst.fit`'s ``y0`` (``"auto"``, ``"zero"``, ``"loop-bottom"``).

    ``inner_loops=True`` appends two :class:`~pihyst.experiments.InnerLoops` segments of
    ``duration_s`` each to the record (one major cycle, then a multi-sine entered from above,
    and the same entered from below), so the fit also sees small loops inside the major one.
    ``sweep`` (a :class:`~pihyst.experiments._trajectories.Sweep`, default none) is appended last, from the
    minimum where the record then rests, so the fit also sees the band the controllers track.
    ``delay`` is :func:`pihyst.fit`'s: ``None`` (default, the chapter's pure hysteresis model),
    ``"auto"`` (the loop delay estimated from this record) or seconds; so is ``creep``
    (``None``: no creep operators, the chapter's model; ``"auto"``; or time constants in s).
    The fit's excitation period is that of ``signal`` (its major loop) when it has a frequency.
    """

    signal: Any = field(default_factory=lambda: Sine(10.0, pp_um=13.0))
    n_play: int = 10
    n_deadzone: int = 4
    mode: str = "invertible"
    spacing: str = "uniform"
    duration_s: float = 2.0
    lead_in_s: float = 1.0
    initial_state: str = "auto"
    inner_loops: bool = False
    sweep: Any = None
    delay: Any = None
    creep: Any = None

    def __post_init__(self) -> None:
        if getattr(self.signal, "kind", None) not in SIGNALS:
            raise ExperimentError(f"unknown identification signal {self.signal!r}")
        _finite("duration_s", self.duration_s, positive=True)
        _finite("lead_in_s", self.lead_in_s, nonneg=True)
        _check_flag("inner_loops", self.inner_loops)
        if self.sweep is not None and not isinstance(self.sweep, Sweep):
            raise ExperimentError(f"`sweep` must be a sweep signal or None; got {self.sweep!r:.80}")
        object.__setattr__(self, "delay", _check_delay(self.delay))
        object.__setattr__(self, "creep", _check_creep(self.creep))

    @property
    def period_s(self) -> float | None:
        """The excitation period the fit's delay and creep rules use: ``signal``'s, when it has a
        frequency (the major loop), else ``None`` (found from the record)."""
        f = getattr(self.signal, "frequency_hz", None)
        return None if f is None else 1.0 / float(f)

    def inner_loop_signals(self) -> tuple:
        """The :class:`~pihyst.experiments.InnerLoops` segments appended to the record (empty unless
        ``inner_loops``), on the major loop of ``signal`` (its frequency, p-p and mean)."""
        if not self.inner_loops:
            return ()
        s = self.signal
        return inner_loop_signals(
            float(getattr(s, "frequency_hz", 10.0)),
            float(getattr(s, "pp_um", 13.0)),
            float(getattr(s, "mean_um", 7.5)),
            major_cycles=1,
            duration_s=self.duration_s,
        )

    def replace(self, **changes) -> IdentificationSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain JSON-able description (the signal as :func:`~pihyst.experiments.signal_to_dict`)."""
        d = dataclasses.asdict(self)
        d["signal"] = signal_to_dict(self.signal)
        d["sweep"] = None if self.sweep is None else signal_to_dict(self.sweep)
        d["creep"] = list(self.creep) if isinstance(self.creep, tuple) else self.creep
        return d


@dataclass(frozen=True)
class RateIdentificationSpec:
    """Constant-rate records for the rate-dependent model (section 4.2, Fig. 11).

    One triangle per rate (um/s, 12.5 um p-p plus margin); each is recorded for ``periods``
    periods (at least ``min_duration_s``) after a lead-in of ``lead_in_periods`` periods.
    ``method`` is :func:`pihyst.rate.fit_rate`'s: ``"joint"`` (default) fits ``W_hat`` and
    ``c`` of the model the controller runs in one output-error-equation fit over all the
    records, with each sample's own rate; ``"lines"`` is the chapter's per-rate slopes and
    straight lines. The per-rate slopes and lines of Fig. 11 are reported either way.
    The default is the joint fit because it fits the same records better with the same
    model (seed 0, per-record output rmse: joint 0.041-0.149 um, lines 0.048-0.231 um,
    per-record slopes 0.037-0.148 um), the positivity bound then acting inside the fit
    rather than on lines drawn through per-rate estimates.
    ``inverse_rate`` is the rate the ``rate-dependent`` controller drives its inverse with
    (:class:`pihyst.experiments._controllers.RateDependent`): ``"predicted"`` (default), the rate of a
    first desired-rate pass's command, estimates the input rate that eq. 16 and the
    identification use; ``"desired"`` is the desired trajectory's rate.
    ``inner_loops=True`` adds two records of inner loops entered from above and below
    (:class:`~pihyst.experiments.InnerLoops` on a 10 Hz major loop of ``pp_um``, the same lead-in,
    ``inner_loop_s`` after it); the joint fit uses every sample's own rate, so they are
    ordinary data for it; the per-rate lines of Fig. 11 do not include them. It needs
    ``method="joint"``. ``delay`` is :func:`pihyst.rate.fit_rate`'s: ``None`` (default) takes
    the delay of the rate-independent model whose thresholds it keeps (none for the chapter's;
    for the delay-aware identification the delay estimated from its record), ``"auto"``
    estimates it from these records, or seconds. The records are aligned by it before the fit.
    """

    rates_um_s: tuple[float, ...] = (25.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 750.0)
    pp_um: float = 13.0
    periods: int = 4
    min_duration_s: float = 0.5
    lead_in_periods: int = 1
    method: str = "joint"
    inverse_rate: str = "predicted"
    inner_loops: bool = False
    inner_loop_s: float = 2.0
    delay: Any = None

    def __post_init__(self) -> None:
        rates = tuple(float(v) for v in self.rates_um_s)
        if len(rates) < 2:
            raise ExperimentError(f"`rates_um_s` needs at least two rates; got {self.rates_um_s!r}")
        for v in rates:
            _finite("rates_um_s", v, positive=True)
        object.__setattr__(self, "rates_um_s", rates)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("min_duration_s", self.min_duration_s, positive=True)
        if self.method not in ("lines", "joint"):
            raise ExperimentError(f'`method` must be "lines" or "joint"; got {self.method!r}')
        if self.inverse_rate not in _ctl.INVERSE_RATES:
            raise ExperimentError(
                f"`inverse_rate` must be one of {_ctl.INVERSE_RATES}; got {self.inverse_rate!r}"
            )
        _check_flag("inner_loops", self.inner_loops)
        _finite("inner_loop_s", self.inner_loop_s, positive=True)
        if self.inner_loops and self.method != "joint":
            raise ExperimentError(
                '`inner_loops` needs method="joint": the per-rate lines need constant-rate records'
            )
        object.__setattr__(self, "delay", _check_delay(self.delay))

    def signals(self) -> tuple[list, float]:
        """The records' desired signals (the triangles, then the inner loops) and their common
        lead-in (s): ``lead_in_periods`` periods of the slowest triangle."""
        signals: list[Any] = [Triangle(rate, pp_um=self.pp_um) for rate in self.rates_um_s]
        lead = self.lead_in_periods * max(1.0 / s.frequency_hz for s in signals)
        if self.inner_loops:
            # Major 10 Hz cycles fill the lead-in, so the inner loops start right after it.
            cycles = math.ceil(lead * 10.0 - 1e-9)
            signals += inner_loop_signals(
                10.0, self.pp_um, 7.5, major_cycles=cycles, duration_s=self.inner_loop_s
            )
        return signals, lead

    def replace(self, **changes) -> RateIdentificationSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain JSON-able description."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ExperimentSpec:
    """Everything that decides an experiment's numbers.

    Parameters
    ----------
    name : str
        Experiment name (``table1``...).
    kind : str
        ``"tracking"`` (signals x controllers x protocols x repeats), ``"identification"``
        or ``"rate-identification"``.
    signals : tuple
        Desired trajectories (:class:`Sine`, :class:`Triangle`, :class:`MultiSine`), um.
    controllers : tuple of str
        Names of registered controllers (:func:`register_controller`).
    protocols : tuple of str
        ``"steady"`` and/or ``"from-rest"``.
    repeats : int
        Runs per condition; each has its own noise seed.
    seed : int
        Root seed: every run's seed derives from it (``numpy.random.SeedSequence``).
    duration_s, lead_in_s, ramp_s : float
        Scored window, steady-state lead-in and the ramp from 0 V.
    actuator : ActuatorParams
        The simulated bench.
    identification, rate_identification : IdentificationSpec, RateIdentificationSpec
        How the models the chapter's controllers need are identified (on the same bench).
    delay_identification, delay_rate_identification : IdentificationSpec, RateIdentificationSpec
        How the models of the delay-aware controllers (``... + delay``) are identified: by
        default the same records plus inner loops (``inner_loops=True``; for the rate-independent
        model also a :class:`~pihyst.experiments._trajectories.Sweep` and ``creep="auto"``), the loop delay
        estimated from the rate-independent identification record (``delay="auto"``) and the
        rate records aligned by that delay (``delay=None``: the base model's). The rate records
        are not used to estimate it: at speed, their major loops mix the delay with the rate
        effect (seed 0: 0.94 ms from them, 0.83 ms from the identification record).
    delay_predictor : {"second-order", "first-order"}
        The extrapolation the delay-aware controllers advance the desired trajectory with
        (:data:`pihyst.model.PREDICTORS`): second order (default) for smooth trajectories,
        first order for ones made of straight segments (``table5``).
    description : str
        One line for listings.
    """

    name: str
    kind: str = "tracking"
    signals: tuple = ()
    controllers: tuple[str, ...] = ()
    protocols: tuple[str, ...] = PROTOCOLS
    repeats: int = 1
    seed: int = 0
    duration_s: float = 5.0
    lead_in_s: float = 1.0
    ramp_s: float = 0.3
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    identification: IdentificationSpec = field(default_factory=IdentificationSpec)
    rate_identification: RateIdentificationSpec = field(default_factory=RateIdentificationSpec)
    description: str = ""
    delay_identification: IdentificationSpec = field(
        default_factory=lambda: IdentificationSpec(
            inner_loops=True, sweep=Sweep(), delay="auto", creep="auto"
        )
    )
    delay_rate_identification: RateIdentificationSpec = field(
        default_factory=lambda: RateIdentificationSpec(inner_loops=True)
    )
    delay_predictor: str = "second-order"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ExperimentError(f"`kind` must be one of {KINDS}; got {self.kind!r}")
        if self.delay_predictor not in PREDICTORS:
            raise ExperimentError(
                f"`delay_predictor` must be one of {list(PREDICTORS)}; got {self.delay_predictor!r}"
            )
        object.__setattr__(self, "signals", tuple(self.signals))
        object.__setattr__(self, "controllers", tuple(self.controllers))
        object.__setattr__(self, "protocols", tuple(self.protocols))
        for p in self.protocols:
            if p not in PROTOCOLS:
                raise ExperimentError(f"unknown protocol {p!r}; expected one of {PROTOCOLS}")
        for s in self.signals:
            if getattr(s, "kind", None) not in SIGNALS:
                raise ExperimentError(f"unknown signal {s!r}; use Sine, Triangle or MultiSine")
        if self.kind == "tracking" and not (self.signals and self.controllers and self.protocols):
            raise ExperimentError(
                f"a tracking experiment needs signals, controllers and protocols; got "
                f"{len(self.signals)} signals, {len(self.controllers)} controllers, "
                f"{len(self.protocols)} protocols"
            )
        for name in ("repeats", "seed"):
            v = integer(name, getattr(self, name), minimum=int(name == "repeats"), error=ExperimentError)
            object.__setattr__(self, name, v)
        _finite("duration_s", self.duration_s, positive=True)
        _finite("lead_in_s", self.lead_in_s, nonneg=True)
        _finite("ramp_s", self.ramp_s, nonneg=True)

    def replace(self, **changes) -> ExperimentSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain JSON-able description (:func:`spec_from_dict` reads it back)."""
        return {
            "format": "pihyst-experiment",
            "version": 1,
            "name": self.name,
            "kind": self.kind,
            "description": self.description,
            "signals": [signal_to_dict(s) for s in self.signals],
            "controllers": list(self.controllers),
            "protocols": list(self.protocols),
            "repeats": int(self.repeats),
            "seed": int(self.seed),
            "duration_s": self.duration_s,
            "lead_in_s": self.lead_in_s,
            "ramp_s": self.ramp_s,
            "actuator": self.actuator.to_dict(),
            "identification": self.identification.to_dict(),
            "rate_identification": self.rate_identification.to_dict(),
            "delay_identification": self.delay_identification.to_dict(),
            "delay_rate_identification": self.delay_rate_identification.to_dict(),
            "delay_predictor": self.delay_predictor,
        }


def identification_trajectory(ident, *, ramp_s: float, dt: float) -> tuple[np.ndarray, slice]:
    """The desired trajectory (um) of an identification record and its fitted window.

    The ramp, ``lead_in_s`` of ``ident.signal``, ``duration_s`` of it, then (``inner_loops``)
    the two :class:`~pihyst.experiments.InnerLoops` segments and the ``sweep``; the window runs to
    the end.
    """
    z, win = build_trajectory(
        ident.signal, duration_s=ident.duration_s, lead_in_s=ident.lead_in_s, ramp_s=ramp_s, dt=dt
    )
    parts = [z[: win.stop]]
    sweep = () if ident.sweep is None else (ident.sweep,)
    for seg in (*ident.inner_loop_signals(), *sweep):
        parts.append(seg(np.arange(round(seg.length_s / dt)) * dt))
    z = np.concatenate(parts)
    return z, slice(win.start, z.size)


#: Fields a document may leave out (older files): the defaults apply.
_OPTIONAL_FIELDS = ("description", "delay_identification", "delay_rate_identification", "delay_predictor")

_TOP_FIELDS = (
    "name", "kind", "signals", "controllers", "protocols", "repeats", "seed", "duration_s",
    "lead_in_s", "ramp_s", "actuator", "identification", "rate_identification",
)  # fmt: skip


def _section(doc: dict, key: str, cls: type) -> dict:
    """``doc[key]`` checked to be a dict whose keys are all fields of ``cls``."""
    sub = doc[key]
    if not isinstance(sub, dict):
        raise ExperimentError(f"`{key}` must be an object (a dict); got {sub!r:.80}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(sub) - known)
    if unknown:
        raise ExperimentError(f"unknown field(s) {unknown} in `{key}`; known: {sorted(known)}")
    return dict(sub)


def _sequence(doc: dict, key: str) -> tuple:
    v = doc[key]
    if not isinstance(v, (list, tuple)):
        raise ExperimentError(f"`{key}` must be a list; got {v!r:.80}")
    return tuple(v)


def _build(key: str, build):
    """``build()``, with any error it raises re-raised as an ExperimentError naming ``key``."""
    try:
        return build()
    except ExperimentError as e:
        raise ExperimentError(f"`{key}`: {e}") from None
    except (PihystError, TypeError, ValueError) as e:
        raise ExperimentError(f"`{key}` is invalid: {e}") from None


def spec_from_dict(doc: dict) -> ExperimentSpec:
    """Build an :class:`ExperimentSpec` from :meth:`ExperimentSpec.to_dict`'s output.

    Parameters
    ----------
    doc : dict
        A ``"pihyst-experiment"`` version 1 document.

    Returns
    -------
    ExperimentSpec

    Raises
    ------
    ExperimentError
        If ``doc`` is not such a document, misses a field, has an unknown one, or a field's
        value is invalid; the message names the field.
    """
    fmt = doc.get("format") if isinstance(doc, dict) else doc
    if fmt != "pihyst-experiment":
        raise ExperimentError(
            f'not an experiment specification: "format" must be "pihyst-experiment"; got {fmt!r}'
        )
    if doc.get("version") != 1:
        raise ExperimentError(f"unknown experiment-specification version {doc.get('version')!r}")
    missing = [k for k in _TOP_FIELDS if k not in doc]
    if missing:
        raise ExperimentError(f"the experiment specification misses field(s) {missing}")
    unknown = sorted(set(doc) - {*_TOP_FIELDS, *_OPTIONAL_FIELDS, "format", "version"})
    if unknown:
        raise ExperimentError(f"unknown field(s) {unknown} in the experiment specification")
    act: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v
        for k, v in _section(doc, "actuator", ActuatorParams).items()
    }
    extra = {
        key: _build(key, lambda key=key, cls=cls, reader=reader: cls(**reader(doc, key)))
        for key, cls, reader in (
            ("delay_identification", IdentificationSpec, _identification_fields),
            ("delay_rate_identification", RateIdentificationSpec, _rate_fields),
        )
        if key in doc
    }
    ident = _identification_fields(doc, "identification")
    rate = _rate_fields(doc, "rate_identification")
    signals = tuple(
        _build(f"signals[{i}]", lambda s=s: signal_from_dict(s))
        for i, s in enumerate(_sequence(doc, "signals"))
    )
    return ExperimentSpec(
        name=doc["name"],
        kind=doc["kind"],
        description=doc.get("description", ""),
        signals=signals,
        controllers=_sequence(doc, "controllers"),
        protocols=_sequence(doc, "protocols"),
        repeats=doc["repeats"],
        seed=doc["seed"],
        duration_s=doc["duration_s"],
        lead_in_s=doc["lead_in_s"],
        ramp_s=doc["ramp_s"],
        actuator=_build("actuator", lambda: ActuatorParams(**act)),
        identification=_build("identification", lambda: IdentificationSpec(**ident)),
        rate_identification=_build("rate_identification", lambda: RateIdentificationSpec(**rate)),
        delay_predictor=doc.get("delay_predictor", "second-order"),
        **extra,
    )


def _identification_fields(doc: dict, key: str) -> dict:
    ident = _section(doc, key, IdentificationSpec)
    if "signal" in ident:
        ident["signal"] = _build(f"{key}.signal", lambda: signal_from_dict(ident["signal"]))
    if ident.get("sweep") is not None:
        ident["sweep"] = _build(f"{key}.sweep", lambda: signal_from_dict(ident["sweep"]))
    return ident


def _rate_fields(doc: dict, key: str) -> dict:
    rate = _section(doc, key, RateIdentificationSpec)
    if "rates_um_s" in rate:
        rate["rates_um_s"] = _sequence(rate, "rates_um_s")
    return rate
