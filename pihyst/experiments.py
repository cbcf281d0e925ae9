"""The chapter's experiments as data: specifications that run to tables (chapter section 5).

An experiment is an :class:`ExperimentSpec`, a frozen value that names everything that decides
its numbers: the desired signals, the controllers, the protocols, the repeats and seeds, the
identification it needs and the simulated actuator it runs on. :func:`run_experiment` runs it
to an :class:`ExperimentResult`: a pandas table with one row per condition (columns that name
the condition, such as ``frequency_hz``, ``controller`` and ``protocol``, then the figures
``rmse_um``, ``rmse_um_std``, ``max_error_um``, ``max_error_um_std``: mean and standard deviation
over the repeats), the per-repeat rows, a Plotly figure of the main result, and
:meth:`ExperimentResult.save`, which writes CSV and JSON with the specification beside them.

Protocols (every tracking result is reported both ways):

``from-rest``
    the actuator starts de-energised, a raised-cosine ramp brings it from 0 V to the signal's
    first value in ``ramp_s``, and the scored window starts right after the ramp;
``steady``
    the same ramp, then ``lead_in_s`` of the same signal, then the scored window.

Named experiments (:func:`list_experiments`, :func:`get_experiment`): ``identification``
(Fig. 10), ``rate-identification`` (Fig. 11), ``table1`` (Table 1, Fig. 13-14), ``table2``
(Table 2, Fig. 15) and ``fig28``. Other modules add their own with :func:`register_experiment`
and their controllers with :func:`register_controller`.

Examples
--------
>>> from pihyst.experiments import get_experiment, run_experiment
>>> spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
...                                         protocols=("steady",), duration_s=1.0)
>>> result = run_experiment(spec)
>>> bool(0.8 < result.table["rmse_um"].iloc[0] < 1.6)
True
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from . import controllers as _ctl
from .actuator import Actuator, ActuatorParams
from .errors import ExperimentCancelled, ExperimentError
from .validate import number

__all__ = [
    "CHAPTER_TABLE1",
    "ExperimentCancelled",
    "ExperimentError",
    "ExperimentResult",
    "ExperimentSpec",
    "IdentificationSpec",
    "MultiSine",
    "RateIdentificationSpec",
    "Sine",
    "Triangle",
    "chapter_comparison",
    "get_experiment",
    "list_experiments",
    "register_controller",
    "register_experiment",
    "run_experiment",
    "spec_from_dict",
]

PROTOCOLS = ("steady", "from-rest")
KINDS = ("tracking", "identification", "rate-identification")
FIGURE_COLUMNS = ("rmse_um", "rmse_um_std", "max_error_um", "max_error_um_std")

#: Chapter Table 1 (rmse, max error in um) per frequency and controller.
CHAPTER_TABLE1: dict[str, dict[float, tuple[float, float]]] = {
    "no-model": {1: (1.13, 2.11), 4: (1.12, 2.07), 7: (1.23, 2.24), 10: (1.19, 2.26),
                 13: (1.21, 2.31), 16: (1.30, 2.49), 19: (1.37, 2.61)},
    "rate-independent": {1: (0.25, 0.63), 4: (0.19, 0.67), 7: (0.18, 0.52), 10: (0.14, 0.46),
                         13: (0.19, 0.53), 16: (0.27, 0.59), 19: (0.34, 0.70)},
    "rate-dependent": {1: (0.21, 0.57), 4: (0.16, 0.46), 7: (0.16, 0.50), 10: (0.17, 0.47),
                       13: (0.17, 0.55), 16: (0.17, 0.53), 19: (0.18, 0.59)},
}  # fmt: skip


def _finite(name: str, value: float, *, positive: bool = False, nonneg: bool = False) -> None:
    number(name, value, positive=positive, nonneg=nonneg, error=ExperimentError)


# --------------------------------------------------------------------------------------------
# Signals


@dataclass(frozen=True)
class Sine:
    """Stationary sinusoid ``z = mean - pp/2 cos(2 pi f t)`` (um), starting at its minimum."""

    frequency_hz: float
    pp_um: float = 12.5
    mean_um: float = 7.5
    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        _finite("frequency_hz", self.frequency_hz, positive=True)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("mean_um", self.mean_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.mean_um - 0.5 * self.pp_um * np.cos(2 * np.pi * self.frequency_hz * t)

    @property
    def label(self) -> str:
        return f"sine {self.frequency_hz:g} Hz"

    def conditions(self) -> dict:
        return {"signal": self.label, "frequency_hz": float(self.frequency_hz)}


@dataclass(frozen=True)
class Triangle:
    """Constant-rate triangle between ``mean -+ pp/2`` (um), starting at its minimum; its
    frequency is ``rate / (2 pp)``."""

    rate_um_s: float
    pp_um: float = 12.5
    mean_um: float = 7.5
    kind: ClassVar[str] = "triangle"

    def __post_init__(self) -> None:
        _finite("rate_um_s", self.rate_um_s, positive=True)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("mean_um", self.mean_um)

    @property
    def frequency_hz(self) -> float:
        return self.rate_um_s / (2 * self.pp_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        phase = np.mod(np.asarray(t) * self.frequency_hz, 1.0)
        tri = 1.0 - 2.0 * np.abs(2.0 * phase - 1.0)  # -1 at phase 0, +1 at phase 1/2
        return self.mean_um + 0.5 * self.pp_um * tri

    @property
    def label(self) -> str:
        return f"triangle {self.rate_um_s:g} um/s"

    def conditions(self) -> dict:
        return {
            "signal": self.label,
            "frequency_hz": float(self.frequency_hz),
            "rate_um_s": float(self.rate_um_s),
        }


@dataclass(frozen=True)
class MultiSine:
    """Superposition of (optionally amplitude-modulated) sinusoids (um).

    ``z = mean + sum_i a_i(t) sin(2 pi f_i t + phi_i)`` with
    ``a_i(t) = A_i (1 - depth_i / 2 + depth_i / 2 sin(2 pi m_i t + psi_i))``;
    ``components`` holds ``(f_i, A_i, phi_i, m_i, depth_i, psi_i)`` tuples
    (Hz, um, rad, Hz, -, rad).
    """

    components: tuple[tuple[float, float, float, float, float, float], ...]
    mean_um: float = 7.5
    name: str = "multi-sine"
    kind: ClassVar[str] = "multisine"

    def __post_init__(self) -> None:
        comps = tuple(tuple(float(v) for v in c) for c in self.components)
        if not comps or any(len(c) != 6 for c in comps):
            raise ExperimentError(
                "`components` must be a non-empty list of (frequency_hz, amplitude_um, phase_rad,"
                f" modulation_hz, depth, modulation_phase_rad); got {self.components!r}"
            )
        for f, a, _, m, depth, _ in comps:
            _finite("frequency_hz", f, positive=True)
            _finite("amplitude_um", a, positive=True)
            _finite("modulation_hz", m, nonneg=True)
            if not 0 <= depth <= 1:
                raise ExperimentError(f"modulation `depth` must be in [0, 1]; got {depth}")
        object.__setattr__(self, "components", comps)
        _finite("mean_um", self.mean_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        z = np.full(t.shape, self.mean_um)
        for f, a, phi, m, depth, psi in self.components:
            env = a * (1 - depth / 2 + depth / 2 * np.sin(2 * np.pi * m * t + psi))
            z += env * np.sin(2 * np.pi * f * t + phi)
        return z

    @property
    def label(self) -> str:
        return self.name

    def conditions(self) -> dict:
        return {"signal": self.label}


SIGNALS: dict[str, type] = {cls.kind: cls for cls in (Sine, Triangle, MultiSine)}


def signal_to_dict(signal) -> dict:
    """JSON-able description of a signal (``kind`` plus its fields)."""
    return {"kind": signal.kind, **dataclasses.asdict(signal)}


def signal_from_dict(doc: dict):
    """Build a signal from :func:`signal_to_dict`'s output."""
    if not isinstance(doc, dict) or doc.get("kind") not in SIGNALS:
        raise ExperimentError(f"unknown signal {doc!r}; known kinds: {sorted(SIGNALS)}")
    fields = {k: v for k, v in doc.items() if k != "kind"}
    if "components" in fields:
        fields["components"] = tuple(tuple(c) for c in fields["components"])
    return SIGNALS[doc["kind"]](**fields)


# --------------------------------------------------------------------------------------------
# Specifications


@dataclass(frozen=True)
class IdentificationSpec:
    """How the rate-independent model is identified (chapter section 5: 10 Hz, 12.5 um p-p).

    The proportional controller drives ``signal``; after ``lead_in_s`` (plus the ramp) the next
    ``duration_s`` are fitted by :func:`pihyst.fit` with ``x_um = volts * nominal gain``.
    The default amplitude has a 4 % margin over the 12.5 um p-p that is tracked.
    ``initial_state`` is :func:`pihyst.fit`'s ``y0`` (``"auto"``, ``"zero"``, ``"loop-bottom"``).
    """

    signal: Any = Sine(10.0, pp_um=13.0)
    n_play: int = 10
    n_deadzone: int = 4
    mode: str = "invertible"
    spacing: str = "uniform"
    duration_s: float = 2.0
    lead_in_s: float = 1.0
    initial_state: str = "auto"

    def __post_init__(self) -> None:
        if self.signal.kind not in SIGNALS:
            raise ExperimentError(f"unknown identification signal {self.signal!r}")
        _finite("duration_s", self.duration_s, positive=True)
        _finite("lead_in_s", self.lead_in_s, nonneg=True)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["signal"] = signal_to_dict(self.signal)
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
    (:class:`pihyst.controllers.RateDependent`): ``"predicted"`` (default), the rate of a
    first desired-rate pass's command, estimates the input rate that eq. 16 and the
    identification use; ``"desired"`` is the desired trajectory's rate.
    """

    rates_um_s: tuple[float, ...] = (25.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 750.0)
    pp_um: float = 13.0
    periods: int = 4
    min_duration_s: float = 0.5
    lead_in_periods: int = 1
    method: str = "joint"
    inverse_rate: str = "predicted"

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

    def to_dict(self) -> dict:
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
        How the models the controllers need are identified (on the same bench).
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

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ExperimentError(f"`kind` must be one of {KINDS}; got {self.kind!r}")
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
            v = getattr(self, name)
            least = int(name == "repeats")
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
                raise ExperimentError(f"`{name}` must be an integer >= {least}; got {v!r}")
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
        }


def spec_from_dict(doc: dict) -> ExperimentSpec:
    """Build an :class:`ExperimentSpec` from :meth:`ExperimentSpec.to_dict`'s output."""
    fmt = doc.get("format") if isinstance(doc, dict) else doc
    if fmt != "pihyst-experiment":
        raise ExperimentError(
            f'not an experiment specification: "format" must be "pihyst-experiment"; got {fmt!r}'
        )
    if doc.get("version") != 1:
        raise ExperimentError(f"unknown experiment-specification version {doc.get('version')!r}")
    act = {k: tuple(v) if isinstance(v, list) else v for k, v in doc["actuator"].items()}
    ident = dict(doc["identification"])
    ident["signal"] = signal_from_dict(ident["signal"])
    rate = dict(doc["rate_identification"])
    rate["rates_um_s"] = tuple(rate["rates_um_s"])
    return ExperimentSpec(
        name=doc["name"],
        kind=doc["kind"],
        description=doc.get("description", ""),
        signals=tuple(signal_from_dict(s) for s in doc["signals"]),
        controllers=tuple(doc["controllers"]),
        protocols=tuple(doc["protocols"]),
        repeats=doc["repeats"],
        seed=doc["seed"],
        duration_s=doc["duration_s"],
        lead_in_s=doc["lead_in_s"],
        ramp_s=doc["ramp_s"],
        actuator=ActuatorParams(**act),
        identification=IdentificationSpec(**ident),
        rate_identification=RateIdentificationSpec(**rate),
    )


# --------------------------------------------------------------------------------------------
# Registries


@dataclass(frozen=True)
class _ControllerEntry:
    factory: Callable[[Any], Any]
    requires: tuple[str, ...]


_CONTROLLERS: dict[str, _ControllerEntry] = {}
_EXPERIMENTS: dict[str, tuple[Callable[[], ExperimentSpec], str]] = {}
_PLUGINS = ("pihyst.singular", "pihyst.table5")


def register_controller(name: str, factory: Callable[[Any], Any], *, requires: Sequence[str] = ()) -> None:
    """Make a controller available to experiments by name.

    Parameters
    ----------
    name : str
        The name experiments use (``ExperimentSpec.controllers``).
    factory : callable
        ``factory(context) -> Controller``; ``context`` has ``actuator``, ``gain_um_per_v``,
        ``model`` (the identified :class:`~pihyst.ModifiedPI`), ``fit`` (its FitResult),
        ``rate_model`` and ``rate_fit`` (identified on first use).
    requires : sequence of str
        Which of ``"model"`` and ``"rate_model"`` the factory uses (for progress planning).
    """
    bad = [r for r in requires if r not in ("model", "rate_model")]
    if bad:
        raise ExperimentError(f"`requires` may name 'model' and 'rate_model'; got {bad}")
    _CONTROLLERS[name] = _ControllerEntry(factory, tuple(requires))


def register_experiment(name: str, factory: Callable[[], ExperimentSpec], *, description: str = "") -> None:
    """Register a named experiment: ``factory()`` returns its :class:`ExperimentSpec`."""
    if not isinstance(name, str) or not name:
        raise ExperimentError(f"an experiment name must be a non-empty string; got {name!r}")
    _EXPERIMENTS[name] = (factory, description)


def _load_plugins() -> None:
    import importlib

    for mod in _PLUGINS:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise


def list_experiments() -> dict[str, str]:
    """Registered experiment names with their one-line descriptions."""
    _load_plugins()
    return {name: desc for name, (_, desc) in _EXPERIMENTS.items()}


def get_experiment(name: str, *, seed: int | None = None, repeats: int | None = None) -> ExperimentSpec:
    """The specification of a registered experiment, optionally with another seed or repeats."""
    _load_plugins()
    if name not in _EXPERIMENTS:
        raise ExperimentError(f"unknown experiment {name!r}; known: {', '.join(_EXPERIMENTS)}")
    spec = _EXPERIMENTS[name][0]()
    changes = {}
    if seed is not None:
        changes["seed"] = seed
    if repeats is not None:
        changes["repeats"] = repeats
    return spec.replace(**changes) if changes else spec


# --------------------------------------------------------------------------------------------
# Running


def _seed(root: int, *path: int) -> int:
    return int(np.random.SeedSequence([int(root), *path]).generate_state(1)[0])


def _ramp(to_um: float, n: int) -> np.ndarray:
    """Raised-cosine ramp from 0 to ``to_um`` over ``n`` samples (0 excluded, end excluded)."""
    if n == 0:
        return np.empty(0)
    return to_um * 0.5 * (1 - np.cos(np.pi * np.arange(n) / n))


def build_trajectory(
    signal, *, duration_s: float, lead_in_s: float, ramp_s: float, dt: float
) -> tuple[np.ndarray, slice]:
    """Desired trajectory (um) from rest: ramp, lead-in of the signal, scored window.

    Returns the trajectory and the slice of the scored window.
    """
    n_ramp = round(ramp_s / dt)
    n_lead = round(lead_in_s / dt)
    n_win = round(duration_s / dt)
    t = np.arange(n_lead + n_win) * dt
    z = signal(t)
    traj = np.concatenate([_ramp(float(z[0]), n_ramp), z])
    return traj, slice(n_ramp + n_lead, n_ramp + n_lead + n_win)


class Cancelled:
    """A cooperative cancellation check: ``check()`` raises once cancelled."""

    def __init__(self, should_stop: Callable[[], bool] | None):
        self._should_stop = should_stop

    def check(self) -> None:
        if self._should_stop is not None and self._should_stop():
            raise ExperimentCancelled("the experiment was cancelled")


class Context:
    """What controller factories see: the bench, and the models identified on it (lazily)."""

    def __init__(self, spec: ExperimentSpec, cancel: Cancelled, step: Callable[[], None] | None = None):
        self.spec = spec
        self.actuator = Actuator(spec.actuator)
        self.gain_um_per_v = self.actuator.nominal_gain_um_per_v
        self._cancel = cancel
        self._step = step or (lambda: None)
        self._fit = None
        self._rate = None
        self.records: dict[str, Any] = {}

    @property
    def fit(self):
        """FitResult of the rate-independent identification (``spec.identification``)."""
        if self._fit is None:
            self._cancel.check()
            self._fit = _identify(self)
            self._step()
        return self._fit

    @property
    def model(self):
        """The identified rate-independent :class:`~pihyst.ModifiedPI`."""
        return self.fit.model

    @property
    def rate_fit(self):
        """Result of the rate identification (``spec.rate_identification``)."""
        if self._rate is None:
            self._rate = _identify_rate(self)
        return self._rate

    @property
    def rate_model(self):
        """The identified rate-dependent model."""
        return self.rate_fit.model


def _identify(ctx: Context):
    from .identification import fit

    ident = ctx.spec.identification
    dt = ctx.spec.actuator.dt
    z, win = build_trajectory(
        ident.signal, duration_s=ident.duration_s, lead_in_s=ident.lead_in_s, ramp_s=ctx.spec.ramp_s, dt=dt
    )
    volts = z / ctx.gain_um_per_v
    run = ctx.actuator.run(volts, seed=_seed(ctx.spec.seed, 1))
    x_um = volts * ctx.gain_um_per_v
    ctx.records["identification"] = (x_um, run.displacement_um, win)
    return fit(
        x_um[: win.stop],
        run.displacement_um[: win.stop],
        skip=win.start,
        n_play=ident.n_play,
        n_deadzone=ident.n_deadzone,
        mode=ident.mode,
        spacing=ident.spacing,
        y0=ident.initial_state,
        dt=dt,
    )


def rate_records(ctx: Context, cancel: Cancelled | None = None, step=None):
    """Constant-rate (triangle) records at every rate of ``spec.rate_identification``.

    Every record has the same lead-in (the ramp, then ``lead_in_periods`` periods of the
    slowest triangle), so one ``skip`` serves them all. Returns a list of
    ``(rate_um_s, x_um, z_um, scored slice)``.
    """
    rid = ctx.spec.rate_identification
    dt = ctx.spec.actuator.dt
    signals = [Triangle(rate, pp_um=rid.pp_um) for rate in rid.rates_um_s]
    lead = rid.lead_in_periods * max(1.0 / s.frequency_hz for s in signals)
    out = []
    for i, sig in enumerate(signals):
        if cancel is not None:
            cancel.check()
        period = 1.0 / sig.frequency_hz
        duration = math.ceil(max(rid.periods * period, rid.min_duration_s) / period) * period
        z, win = build_trajectory(sig, duration_s=duration, lead_in_s=lead, ramp_s=ctx.spec.ramp_s, dt=dt)
        volts = z / ctx.gain_um_per_v
        run = ctx.actuator.run(volts, seed=_seed(ctx.spec.seed, 2, i))
        out.append((sig.rate_um_s, volts * ctx.gain_um_per_v, run.displacement_um, win))
        if step is not None:
            step()
    return out


def _identify_rate(ctx: Context):
    """Section 4.2: slopes per rate with the 10 Hz model's thresholds and saturation held
    fixed, then a straight line per slope (:func:`pihyst.rate.fit_rate`)."""
    from .rate import fit_rate

    base = ctx.model
    records = rate_records(ctx, ctx._cancel, ctx._step)
    ctx.records["rate"] = records
    ctx._cancel.check()
    result = fit_rate(
        [(x[: w.stop], z[: w.stop], rate) for rate, x, z, w in records],
        base=base,
        skip=records[0][3].start,
        dt=ctx.spec.actuator.dt,
        method=ctx.spec.rate_identification.method,
    )
    ctx._step()
    return result


def _metrics(measured: np.ndarray, desired: np.ndarray) -> tuple[float, float]:
    e = measured - desired
    return float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e)))


def _condition_columns(spec: ExperimentSpec) -> list[str]:
    cols = ["experiment"]
    for s in spec.signals:
        for k in s.conditions():
            if k not in cols:
                cols.append(k)
    return [*cols, "controller", "protocol"]


def aggregate(raw: pd.DataFrame, condition_columns: Sequence[str]) -> pd.DataFrame:
    """Mean and (population) standard deviation over repeats, one row per condition."""
    if raw.empty:
        return pd.DataFrame(columns=[*condition_columns, *FIGURE_COLUMNS, "repeats"])
    g = raw.groupby(list(condition_columns), sort=False, dropna=False)
    out = g.agg(
        rmse_um=("rmse_um", "mean"),
        rmse_um_std=("rmse_um", lambda v: v.std(ddof=0)),
        max_error_um=("max_error_um", "mean"),
        max_error_um_std=("max_error_um", lambda v: v.std(ddof=0)),
        repeats=("rmse_um", "size"),
    )
    return out.reset_index()


def _plan_steps(spec: ExperimentSpec) -> int:
    if spec.kind == "identification":
        return 1
    n_rate = len(spec.rate_identification.rates_um_s) + 1
    if spec.kind == "rate-identification":
        return n_rate + 1
    needs: set[str] = set()
    for c in spec.controllers:
        needs.update(_controller_entry(c).requires)
    return (
        ("model" in needs)
        + ("rate_model" in needs) * (n_rate + ("model" not in needs))
        + len(spec.signals) * len(spec.controllers) * len(spec.protocols) * spec.repeats
    )


def _controller_entry(name: str) -> _ControllerEntry:
    _load_plugins()
    if name not in _CONTROLLERS:
        raise ExperimentError(f"unknown controller {name!r}; known: {', '.join(_CONTROLLERS)}")
    return _CONTROLLERS[name]


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """What :func:`run_experiment` returns.

    Attributes
    ----------
    spec : ExperimentSpec
    table : DataFrame
        One row per condition: condition columns, then ``rmse_um``, ``rmse_um_std``,
        ``max_error_um``, ``max_error_um_std`` and ``repeats`` (identification experiments:
        their own figures, see ``info``).
    raw : DataFrame
        One row per run (with ``repeat`` and ``seed``).
    info : dict
        JSON-able extras: identified models' summaries, rate-fit quality, wall time.
    traces : dict
        Per condition label, the first repeat's scored ``t``, ``desired``, ``measured`` and
        ``command_v`` arrays (for figures; not saved).
    """

    spec: ExperimentSpec
    table: pd.DataFrame
    raw: pd.DataFrame
    info: dict
    traces: dict = field(repr=False)

    def figure(self):
        """The main result as a Plotly figure."""
        return _figure(self)

    def comparison(self) -> pd.DataFrame | None:
        """The table beside the chapter's numbers (Table 1 and Table 5), else ``None``."""
        if self.spec.name == "table5":
            from .table5 import table5_comparison

            return table5_comparison(self)
        return chapter_comparison(self.table) if self.spec.name == "table1" else None

    def save(self, out_dir: str | os.PathLike) -> Path:
        """Write ``table.csv``, ``table.json``, ``runs.csv``, ``spec.json``, ``info.json`` and
        ``figure.json`` into ``out_dir`` (created if needed).

        All files are written into a temporary folder beside ``out_dir`` that then replaces it,
        so a crash leaves the previous complete result or the new one, never a mixture.
        """
        out = Path(out_dir)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
        try:
            self.table.to_csv(tmp / "table.csv", index=False)
            (tmp / "table.json").write_text(self.table.to_json(orient="records", indent=1))
            self.raw.to_csv(tmp / "runs.csv", index=False)
            (tmp / "spec.json").write_text(json.dumps(self.spec.to_dict(), indent=2) + "\n")
            (tmp / "info.json").write_text(json.dumps(self.info, indent=2, default=float) + "\n")
            (tmp / "figure.json").write_text(self.figure().to_json())
            for f in tmp.iterdir():
                with open(f, "rb") as fh:
                    os.fsync(fh.fileno())
            old = None
            if out.exists():
                old = out.parent / f".{out.name}.old-{os.getpid()}-{time.monotonic_ns()}"
                os.replace(out, old)
            os.replace(tmp, out)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return out


def chapter_comparison(table: pd.DataFrame, protocol: str = "steady") -> pd.DataFrame:
    """Measured rmse and max error per frequency and controller beside chapter Table 1."""
    rows = []
    sel = table[table["protocol"] == protocol] if "protocol" in table else table
    for _, r in sel.iterrows():
        ref = CHAPTER_TABLE1.get(r["controller"], {}).get(round(r["frequency_hz"]))
        rows.append(
            {
                "frequency_hz": r["frequency_hz"],
                "controller": r["controller"],
                "rmse_um": r["rmse_um"],
                "chapter_rmse_um": ref[0] if ref else np.nan,
                "max_error_um": r["max_error_um"],
                "chapter_max_error_um": ref[1] if ref else np.nan,
            }
        )
    return pd.DataFrame(rows)


def run_experiment(
    spec: ExperimentSpec,
    *,
    on_progress: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> ExperimentResult:
    """Run an experiment to its table.

    Parameters
    ----------
    spec : ExperimentSpec
    on_progress : callable, optional
        ``on_progress(done, total)`` after every step (an identification record or a run).
    on_row : callable, optional
        ``on_row(row)`` with each run's row as soon as it is done (partial results).
    should_stop : callable, optional
        Polled between steps (each a fraction of a second); when it returns true the run
        stops with :class:`ExperimentCancelled`.

    Returns
    -------
    ExperimentResult
    """
    if not isinstance(spec, ExperimentSpec):
        raise ExperimentError(f"`spec` must be an ExperimentSpec; got {type(spec).__name__}")
    started = time.perf_counter()
    cancel = Cancelled(should_stop)
    total = _plan_steps(spec)
    done = 0

    def step() -> None:
        nonlocal done
        done += 1
        if on_progress is not None:
            on_progress(min(done, total), total)

    ctx = Context(spec, cancel, step)
    if spec.kind == "identification":
        result = _run_identification(spec, ctx)
    elif spec.kind == "rate-identification":
        result = _run_rate_identification(spec, ctx)
    else:
        result = _run_tracking(spec, ctx, cancel, step, on_row)
    result.info["wall_time_s"] = time.perf_counter() - started
    if on_progress is not None:
        on_progress(total, total)
    return result


def _run_tracking(spec, ctx, cancel, step, on_row) -> ExperimentResult:
    dt = spec.actuator.dt
    built = {}
    for name in spec.controllers:
        cancel.check()
        built[name] = _controller_entry(name).factory(ctx)
    rows, traces = [], {}
    for si, signal in enumerate(spec.signals):
        for pi_, protocol in enumerate(spec.protocols):
            lead = spec.lead_in_s if protocol == "steady" else 0.0
            desired, win = build_trajectory(
                signal, duration_s=spec.duration_s, lead_in_s=lead, ramp_s=spec.ramp_s, dt=dt
            )
            for name in spec.controllers:
                cancel.check()
                volts = built[name].command(desired, dt)
                for rep in range(spec.repeats):
                    cancel.check()
                    seed = _seed(spec.seed, 3, si, pi_, rep)
                    run = ctx.actuator.run(volts, seed=seed)
                    rmse, emax = _metrics(run.displacement_um[win], desired[win])
                    row = {
                        "experiment": spec.name,
                        **signal.conditions(),
                        "controller": name,
                        "protocol": protocol,
                        "repeat": rep,
                        "seed": seed,
                        "rmse_um": rmse,
                        "max_error_um": emax,
                    }
                    rows.append(row)
                    if rep == 0:
                        traces[(signal.label, name, protocol)] = {
                            "t": (np.arange(win.stop - win.start)) * dt,
                            "desired": desired[win],
                            "measured": run.displacement_um[win],
                            "command_v": volts[win],
                        }
                    if on_row is not None:
                        on_row(dict(row))
                    step()
    raw = pd.DataFrame(rows)
    cols = _condition_columns(spec)
    info: dict[str, Any] = {}
    if ctx._fit is not None:
        info["identification"] = ctx.fit.summary()
    if ctx._rate is not None:
        info["rate_identification"] = _rate_info(ctx.rate_fit)
    return ExperimentResult(spec, aggregate(raw, cols), raw, info, traces)


def _run_identification(spec, ctx) -> ExperimentResult:
    fr = ctx.fit
    x, z, win = ctx.records["identification"]
    ident = spec.identification
    row = {
        "experiment": spec.name,
        **ident.signal.conditions(),
        "n_play": ident.n_play,
        "n_deadzone": ident.n_deadzone,
        "mode": ident.mode,
        "rmse_um": fr.train_rmse,
        "max_error_um": fr.train_max_error,
    }
    table = pd.DataFrame([row])
    slopes = pd.DataFrame(
        {
            "experiment": spec.name,
            "slope_index": np.arange(fr.model.slopes.size),
            "threshold_um": fr.model.r,
            "slope": fr.model.slopes,
        }
    )
    info = {"identification": fr.summary(), "slopes": slopes.to_dict(orient="list")}
    traces = {"identification": {"x_um": x[win], "measured": z[win], "fitted": fr.model(x[: win.stop])[win]}}
    return ExperimentResult(spec, table, slopes, info, traces)


def _rate_info(rf) -> dict:
    return {
        "rates_um_s": [float(v) for v in np.asarray(rf.rates)],
        "slopes": np.asarray(rf.slopes_per_rate).tolist(),
        "intercepts": [float(v) for v in np.asarray(rf.intercepts)],
        "c": [float(v) for v in np.asarray(rf.coefficients)],
        "r2": [float(v) for v in np.asarray(rf.r_squared)],
        "positive": bool(rf.positive),
        "method": rf.method,
        "model_W_hat": [float(v) for v in rf.model.W_hat],
        "model_c": [float(v) for v in rf.model.c],
        "record_rmse_um": [float(v) for v in rf.record_rmse],
        "model_rmse_um": [float(v) for v in rf.line_rmse],
    }


def _run_rate_identification(spec, ctx) -> ExperimentResult:
    rf = ctx.rate_fit
    info = {"rate_identification": _rate_info(rf)}
    slopes = np.asarray(rf.slopes_per_rate)
    rates = np.asarray(rf.rates, dtype=float)
    raw_rows = []
    for i, rate in enumerate(rates):
        for j in range(slopes.shape[1]):
            raw_rows.append(
                {"experiment": spec.name, "rate_um_s": rate, "slope_index": j, "slope": float(slopes[i, j])}
            )
    table = pd.DataFrame(
        {
            "experiment": spec.name,
            "slope_index": np.arange(slopes.shape[1]),
            "intercept": np.asarray(rf.intercepts, dtype=float),
            "c_per_um_s": np.asarray(rf.coefficients, dtype=float),
            "r2": np.asarray(rf.r_squared, dtype=float),
            # The model the rate-dependent controller runs (the lines unless method="joint").
            "model_W_hat": np.asarray(rf.model.W_hat, dtype=float),
            "model_c_per_um_s": np.asarray(rf.model.c, dtype=float),
        }
    )
    return ExperimentResult(spec, table, pd.DataFrame(raw_rows), info, {})


# --------------------------------------------------------------------------------------------
# The chapter's controllers and experiments


def _no_model(ctx: Context):
    return _ctl.NoModel(ctx.gain_um_per_v)


def _rate_independent(ctx: Context):
    return _ctl.RateIndependent(ctx.model, ctx.gain_um_per_v)


def _rate_dependent(ctx: Context):
    return _ctl.RateDependent(
        ctx.rate_model, ctx.gain_um_per_v, rate=ctx.spec.rate_identification.inverse_rate
    )


register_controller("no-model", _no_model)
register_controller("rate-independent", _rate_independent, requires=("model",))
register_controller("rate-dependent", _rate_dependent, requires=("rate_model",))

CONTROLLERS3 = ("no-model", "rate-independent", "rate-dependent")

#: Table 2's profile: superimposed modulated 1, 10 and 19 Hz sinusoids (chapter Fig. 15).
TABLE2_SIGNAL = MultiSine(
    components=(
        (1.0, 3.0, 0.0, 0.23, 0.6, 0.0),
        (10.0, 1.6, 0.7, 0.37, 0.8, 1.9),
        (19.0, 1.0, 2.1, 0.61, 0.8, 4.0),
    ),
    name="modulated 1+10+19 Hz",
)
#: Fig. 28's non-periodic superposition: incommensurate frequencies, no common period.
FIG28_SIGNAL = MultiSine(
    components=(
        (0.7, 2.2, 0.0, 0, 0, 0),
        (2.9, 1.6, 1.1, 0, 0, 0),
        (6.3, 1.0, 2.3, 0, 0, 0),
        (11.9, 0.7, 0.4, 0, 0, 0),
        (17.3, 0.4, 3.0, 0, 0, 0),
    ),
    name="non-periodic superposition",
)

register_experiment(
    "identification",
    lambda: ExperimentSpec(
        "identification",
        kind="identification",
        description="Fig. 10: modified PI fit, 10 Hz 12.5 um p-p (10 play, 4 dead-zone)",
    ),
    description="Fig. 10: modified PI fit, 10 Hz 12.5 um p-p sinusoid (10 play, 4 dead-zone)",
)
register_experiment(
    "rate-identification",
    lambda: ExperimentSpec(
        "rate-identification",
        kind="rate-identification",
        description="Fig. 11: slopes against rate, 25-750 um/s triangles",
    ),
    description="Fig. 11: PI slopes against actuation rate from 25-750 um/s triangles",
)
register_experiment(
    "table1",
    lambda: ExperimentSpec(
        "table1",
        signals=tuple(Sine(f) for f in (1.0, 4.0, 7.0, 10.0, 13.0, 16.0, 19.0)),
        controllers=CONTROLLERS3,
        repeats=3,
        description="Table 1: 12.5 um p-p sinusoids 1-19 Hz, three controllers, 3 repeats",
    ),
    description="Table 1: 12.5 um p-p sinusoids at 1-19 Hz, three controllers, 3 repeats",
)
register_experiment(
    "table2",
    lambda: ExperimentSpec(
        "table2",
        signals=(TABLE2_SIGNAL,),
        controllers=CONTROLLERS3,
        repeats=7,
        description="Table 2: modulated 1, 10, 19 Hz profile, three controllers, 7 repeats",
    ),
    description="Table 2: modulated 1+10+19 Hz nonstationary profile, 7 repeats",
)
register_experiment(
    "fig28",
    lambda: ExperimentSpec(
        "fig28",
        signals=(FIG28_SIGNAL,),
        controllers=CONTROLLERS3,
        repeats=3,
        description="Fig. 28: non-periodic superposition of sinusoids",
    ),
    description="Fig. 28: non-periodic superposition of five sinusoids",
)


# --------------------------------------------------------------------------------------------
# Figures

_COLOURS = {"no-model": "#7f7f7f", "rate-independent": "#1f77b4", "rate-dependent": "#d62728"}


def _figure(result: ExperimentResult):
    import plotly.graph_objects as go

    spec = result.spec
    fig = go.Figure()
    if spec.kind == "identification":
        tr = result.traces["identification"]
        fig.add_scatter(x=tr["x_um"], y=tr["measured"], mode="lines", name="measured")
        fig.add_scatter(x=tr["x_um"], y=tr["fitted"], mode="lines", name="model", line={"dash": "dash"})
        fig.update_layout(
            title=f"{spec.name}: measured and identified loop (chapter Fig. 10)",
            xaxis_title="input x = volts * nominal gain (um)",
            yaxis_title="displacement (um)",
        )
    elif spec.kind == "rate-identification":
        info = result.info["rate_identification"]
        rates = np.asarray(info["rates_um_s"])
        slopes = np.asarray(info["slopes"])
        line_v = np.linspace(0.0, rates.max(), 50)
        for j in range(slopes.shape[1]):
            colour = f"hsl({int(300 * j / max(1, slopes.shape[1] - 1))},70%,45%)"
            fig.add_scatter(
                x=rates,
                y=slopes[:, j],
                mode="markers",
                name=f"W_h{j}",
                marker={"color": colour},
                legendgroup=str(j),
            )
            fig.add_scatter(
                x=line_v,
                y=info["intercepts"][j] + info["c"][j] * line_v,
                mode="lines",
                line={"color": colour},
                showlegend=False,
                legendgroup=str(j),
                hovertext=f"R^2 = {info['r2'][j]:.3f}",
            )
        fig.update_layout(
            title=f"{spec.name}: slopes against rate (chapter Fig. 11)",
            xaxis_title="actuation rate (um/s)",
            yaxis_title="slope W_hi",
        )
    elif "frequency_hz" in result.table and len(spec.signals) > 1:
        for (ctrl, prot), g in result.table.groupby(["controller", "protocol"], sort=False):
            fig.add_scatter(
                x=g["frequency_hz"],
                y=g["rmse_um"],
                name=f"{ctrl} ({prot})",
                mode="lines+markers",
                error_y={"type": "data", "array": g["rmse_um_std"]},
                line={"color": _COLOURS.get(ctrl), "dash": "solid" if prot == "steady" else "dot"},
            )
        if spec.name == "table1":
            for ctrl, ref in CHAPTER_TABLE1.items():
                fig.add_scatter(
                    x=list(ref),
                    y=[v[0] for v in ref.values()],
                    mode="markers",
                    name=f"{ctrl} (chapter)",
                    marker={"symbol": "x", "color": _COLOURS.get(ctrl)},
                )
        fig.update_layout(
            title=f"{spec.name}: tracking rmse against frequency",
            xaxis_title="frequency (Hz)",
            yaxis_title="rmse (um)",
        )
    else:
        first = True
        for (_, ctrl, prot), tr in result.traces.items():
            if prot != "steady" and "steady" in spec.protocols:
                continue
            if first:
                fig.add_scatter(
                    x=tr["t"], y=tr["desired"], name="desired", mode="lines", line={"color": "black"}
                )
                first = False
            fig.add_scatter(
                x=tr["t"],
                y=tr["measured"] - tr["desired"],
                mode="lines",
                name=f"error, {ctrl}",
                line={"color": _COLOURS.get(ctrl)},
                yaxis="y2",
            )
        fig.update_layout(
            title=f"{spec.name}: desired trajectory and tracking errors",
            xaxis_title="time in scored window (s)",
            yaxis_title="desired (um)",
            yaxis2={"title": "error (um)", "overlaying": "y", "side": "right"},
        )
    return fig
