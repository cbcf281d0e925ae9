"""Running an experiment specification to its result (chapter section 5).

:func:`run` runs an :class:`~pihyst.experiments.ExperimentSpec` with the controllers it is
given (by name, as :class:`ControllerEntry` values; :mod:`pihyst.experiments` holds the chapter's)
to an :class:`ExperimentResult`: a pandas table with one row per condition (columns that name
the condition, such as ``frequency_hz``, ``controller`` and ``protocol``, then the figures
``rmse_um``, ``rmse_um_std``, ``max_error_um``, ``max_error_um_std``: mean and standard deviation
over the repeats), the per-repeat rows, and :meth:`ExperimentResult.save`, which writes CSV and
JSON with the specification beside them.

Protocols (every tracking result is reported both ways):

``from-rest``
    the actuator starts de-energised, a raised-cosine ramp brings it from 0 V to the signal's
    first value in ``ramp_s``, and the scored window starts right after the ramp;
``steady``
    the same ramp, then ``lead_in_s`` of the same signal, then the scored window.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..actuator._simulator import Actuator
from ..errors import ExperimentCancelled, ExperimentError
from ..files._outputs import new_result_folder
from ._chapter_numbers import comparison
from ._spec import ExperimentSpec, identification_trajectory
from ._trajectories import Triangle, build_trajectory

__all__ = [
    "FIGURE_COLUMNS",
    "REQUIREMENTS",
    "Cancelled",
    "Context",
    "ControllerEntry",
    "ExperimentResult",
    "aggregate",
    "condition_columns",
    "delay_summary",
    "identification_trajectory",
    "rate_records",
    "run",
]

FIGURE_COLUMNS = ("rmse_um", "rmse_um_std", "max_error_um", "max_error_um_std")


#: What a controller factory can ask the context for (each identified on first use).
REQUIREMENTS = ("model", "rate_model", "delay_model", "delay_rate_model")


@dataclass(frozen=True)
class ControllerEntry:
    """A controller experiments can name.

    Attributes
    ----------
    factory : callable
        ``factory(context) -> Controller``; ``context`` is a :class:`Context`.
    requires : tuple of str
        Which of :data:`REQUIREMENTS` the factory uses (for progress planning): ``"model"``,
        ``"rate_model"`` (the chapter's identification), ``"delay_model"``,
        ``"delay_rate_model"`` (the delay-aware identification).
    """

    factory: Callable[[Any], Any]
    requires: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "requires", tuple(self.requires))
        bad = [r for r in self.requires if r not in REQUIREMENTS]
        if bad:
            raise ExperimentError(f"`requires` may name {', '.join(map(repr, REQUIREMENTS))}; got {bad}")


def _seed(root: int, *path: int) -> int:
    return int(np.random.SeedSequence([int(root), *path]).generate_state(1)[0])


class Cancelled:
    """A cooperative cancellation check: ``check()`` raises once cancelled."""

    def __init__(self, should_stop: Callable[[], bool] | None):
        self._should_stop = should_stop

    def check(self) -> None:
        """Raise :class:`~pihyst.errors.ExperimentCancelled` if the run should stop."""
        if self._should_stop is not None and self._should_stop():
            raise ExperimentCancelled("the experiment was cancelled")


class Context:
    """What controller factories see: the bench, and the models identified on it (lazily).

    ``fit``/``model`` and ``rate_fit``/``rate_model`` follow ``spec.identification`` and
    ``spec.rate_identification`` (the chapter's); ``delay_fit``/``delay_model`` and
    ``delay_rate_fit``/``delay_rate_model`` follow ``spec.delay_identification`` and
    ``spec.delay_rate_identification``. A record both identifications share (same command,
    same seed) is measured once.

    Attributes
    ----------
    cancellation : Cancelled
        The run's cancellation check; an identification calls ``cancellation.check()`` between
        records.
    progress_step : callable
        Called with no argument once per finished step (a record or an identification), for the
        run's progress.
    """

    def __init__(self, spec: ExperimentSpec, cancel: Cancelled, step: Callable[[], None] | None = None):
        self.spec = spec
        self.actuator = Actuator(spec.actuator)
        self.gain_um_per_v = self.actuator.nominal_gain_um_per_v
        self.cancellation = cancel
        self.progress_step = step or (lambda: None)
        self._fits: dict[str, Any] = {}
        self._measured: dict[tuple, np.ndarray] = {}
        self.records: dict[str, Any] = {}

    def measure(self, volts: np.ndarray, seed: int) -> np.ndarray:
        """The bench's displacement (um) for a command (V) and noise seed (cached)."""
        key = (seed, volts.size, hash(volts.tobytes()))
        if key not in self._measured:
            self._measured[key] = self.actuator.run(volts, seed=seed).displacement_um
        return self._measured[key]

    def _get(self, name: str, identify: Callable[[], Any]):
        if name not in self._fits:
            self.cancellation.check()
            self._fits[name] = identify()
        return self._fits[name]

    def identified(self, name: str) -> bool:
        """Whether the fit ``name`` (``"fit"``, ``"rate_fit"``, ``"delay_fit"``, ``"delay_rate_fit"``) ran."""
        return name in self._fits

    @property
    def fit(self):
        """FitResult of the rate-independent identification (``spec.identification``)."""
        return self._get("fit", lambda: _identify(self, self.spec.identification, "identification"))

    @property
    def model(self):
        """The identified rate-independent :class:`~pihyst.ModifiedPI`."""
        return self.fit.model

    @property
    def rate_fit(self):
        """Result of the rate identification (``spec.rate_identification``)."""
        return self._get(
            "rate_fit", lambda: _identify_rate(self, self.spec.rate_identification, self.model, "rate")
        )

    @property
    def rate_model(self):
        """The identified rate-dependent model."""
        return self.rate_fit.model

    @property
    def delay_fit(self):
        """FitResult of the delay-aware identification (``spec.delay_identification``)."""
        return self._get(
            "delay_fit", lambda: _identify(self, self.spec.delay_identification, "delay_identification")
        )

    @property
    def delay_model(self):
        """The delay-aware rate-independent model (its ``delay`` the estimate)."""
        return self.delay_fit.model

    @property
    def delay_rate_fit(self):
        """Result of the delay-aware rate identification (``spec.delay_rate_identification``),
        on the delay-aware model's thresholds and saturation."""
        return self._get(
            "delay_rate_fit",
            lambda: _identify_rate(self, self.spec.delay_rate_identification, self.delay_model, "delay_rate"),
        )

    @property
    def delay_rate_model(self):
        """The delay-aware rate-dependent model."""
        return self.delay_rate_fit.model


def _identify(ctx: Context, ident, key: str):
    from ..identification._fit import fit

    dt = ctx.spec.actuator.dt
    z, win = identification_trajectory(ident, ramp_s=ctx.spec.ramp_s, dt=dt)
    volts = z / ctx.gain_um_per_v
    measured = ctx.measure(volts, _seed(ctx.spec.seed, 1))
    x_um = volts * ctx.gain_um_per_v
    ctx.records[key] = (x_um, measured, win)
    result = fit(
        x_um[: win.stop],
        measured[: win.stop],
        skip=win.start,
        n_play=ident.n_play,
        n_deadzone=ident.n_deadzone,
        mode=ident.mode,
        spacing=ident.spacing,
        y0=ident.initial_state,
        dt=dt,
        delay=ident.delay,
        creep=ident.creep,
        period=ident.period_s,
    )
    ctx.progress_step()
    return result


def rate_records(ctx: Context, cancel: Cancelled | None = None, step=None, rid=None):
    """Constant-rate (triangle) records at every rate of ``rid`` (default ``spec.rate_identification``),
    then its inner-loop records if it asks for them.

    Every record has the same lead-in (the ramp, then ``lead_in_periods`` periods of the
    slowest triangle), so one ``skip`` serves them all. Returns a list of
    ``(rate_um_s, x_um, z_um, scored slice)``; an inner-loop record's rate is its mean rate
    over the scored window.
    """
    rid = ctx.spec.rate_identification if rid is None else rid
    dt = ctx.spec.actuator.dt
    signals, lead = rid.signals()
    out = []
    for i, sig in enumerate(signals):
        if cancel is not None:
            cancel.check()
        if isinstance(sig, Triangle):
            period = 1.0 / sig.frequency_hz
            duration = math.ceil(max(rid.periods * period, rid.min_duration_s) / period) * period
        else:
            duration = sig.length_s - lead
        z, win = build_trajectory(sig, duration_s=duration, lead_in_s=lead, ramp_s=ctx.spec.ramp_s, dt=dt)
        volts = z / ctx.gain_um_per_v
        measured = ctx.measure(volts, _seed(ctx.spec.seed, 2, i))
        x = volts * ctx.gain_um_per_v
        rate = sig.rate_um_s if isinstance(sig, Triangle) else float(np.mean(np.abs(np.diff(x[win]))) / dt)
        out.append((rate, x, measured, win))
        if step is not None:
            step()
    return out


def _identify_rate(ctx: Context, rid, base, key: str):
    """Section 4.2: slopes per rate with the 10 Hz model's thresholds and saturation held
    fixed, then a straight line per slope (:func:`pihyst.rate.fit_rate`)."""
    from ..rate import fit_rate

    records = rate_records(ctx, ctx.cancellation, ctx.progress_step, rid)
    ctx.records[key] = records
    ctx.cancellation.check()
    result = fit_rate(
        [(x[: w.stop], z[: w.stop], rate) for rate, x, z, w in records],
        base=base,
        skip=records[0][3].start,
        dt=ctx.spec.actuator.dt,
        method=rid.method,
        delay=rid.delay,
    )
    ctx.progress_step()
    return result


def delay_summary(fit_result) -> dict:
    """The loop delay a fit estimated (or was given), JSON-able: ``delay_s``,
    ``delay_uncertainty_s`` (standard uncertainty, ``None`` when given), ``delay_samples`` and
    ``method`` (``"auto"``: estimated from the record; ``"given"``)."""
    u = getattr(fit_result, "delay_uncertainty", math.nan)
    delay = float(getattr(fit_result, "delay", fit_result.model.delay))
    return {
        "delay_s": delay,
        "delay_uncertainty_s": float(u) if math.isfinite(u) else None,
        "delay_samples": delay / fit_result.model.dt,
        "method": getattr(fit_result, "delay_method", "given"),
    }


def _metrics(measured: np.ndarray, desired: np.ndarray) -> tuple[float, float]:
    e = measured - desired
    return float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e)))


def condition_columns(spec: ExperimentSpec) -> list[str]:
    """The columns that name a tracking condition: experiment, signal conditions, controller, protocol."""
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


def _rate_steps(rid) -> int:
    return len(rid.rates_um_s) + 2 * bool(rid.inner_loops) + 1


def _plan_steps(spec: ExperimentSpec, controllers: Mapping[str, ControllerEntry]) -> int:
    if spec.kind == "identification":
        return 1
    if spec.kind == "rate-identification":
        return _rate_steps(spec.rate_identification) + 1
    needs: set[str] = set()
    for c in spec.controllers:
        needs.update(_controller_entry(controllers, c).requires)
    if "rate_model" in needs:
        needs.add("model")
    if "delay_rate_model" in needs:
        needs.add("delay_model")
    cost = {
        "model": 1,
        "delay_model": 1,
        "rate_model": _rate_steps(spec.rate_identification),
        "delay_rate_model": _rate_steps(spec.delay_rate_identification),
    }
    return (
        sum(cost[n] for n in needs)
        + len(spec.signals) * len(spec.controllers) * len(spec.protocols) * spec.repeats
    )


def _controller_entry(controllers: Mapping[str, ControllerEntry], name: str) -> ControllerEntry:
    if name not in controllers:
        raise ExperimentError(f"unknown controller {name!r}; known: {', '.join(controllers)}")
    return controllers[name]


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """What :func:`run` returns.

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
        """The main result as a Plotly figure (:func:`pihyst.experiments._figures.experiment_figure`)."""
        from . import _figures as figures

        return figures.experiment_figure(self)

    def comparison(self) -> pd.DataFrame | None:
        """The table beside the chapter's numbers (Table 1 and Table 5), else ``None``."""
        return comparison(self)

    def save(self, out_dir: str | os.PathLike) -> Path:
        """Write ``table.csv``, ``table.json``, ``runs.csv``, ``spec.json``, ``info.json`` and,
        when Plotly is installed (``pihyst[workbench]``), ``figure.json`` into a new folder;
        returns it.

        The folder is ``out_dir`` when that does not exist yet, else a new subfolder
        ``out_dir/NAME-YYYYmmdd-HHMMSS[-n]`` of it (:func:`pihyst.files._outputs.new_result_folder`):
        nothing already there is replaced, moved or deleted. The files are written into a
        temporary folder that is renamed once complete, so a crash leaves no partial result;
        they get the user's usual permissions.

        Raises
        ------
        OutputError
            ``out_dir`` exists and is not a folder (a file, a device, a dangling link).
        """
        from . import _figures as figures

        def fill(tmp: Path) -> None:
            self.table.to_csv(tmp / "table.csv", index=False)
            (tmp / "table.json").write_text(self.table.to_json(orient="records", indent=1))
            self.raw.to_csv(tmp / "runs.csv", index=False)
            (tmp / "spec.json").write_text(json.dumps(self.spec.to_dict(), indent=2) + "\n")
            (tmp / "info.json").write_text(json.dumps(self.info, indent=2, default=float) + "\n")
            if figures.plotly_available():
                (tmp / "figure.json").write_text(self.figure().to_json())

        return new_result_folder(out_dir, self.spec.name, fill)


def run(
    spec: ExperimentSpec,
    controllers: Mapping[str, ControllerEntry],
    *,
    on_progress: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> ExperimentResult:
    """Run an experiment to its table.

    Parameters
    ----------
    spec : ExperimentSpec
    controllers : mapping of str to ControllerEntry
        The controllers ``spec.controllers`` may name (:data:`pihyst.experiments._chapter.CONTROLLERS`).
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
    total = _plan_steps(spec, controllers)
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
        result = _run_tracking(spec, controllers, ctx, cancel, step, on_row)
    result.info["wall_time_s"] = time.perf_counter() - started
    if on_progress is not None:
        on_progress(total, total)
    return result


def _run_tracking(spec, controllers, ctx, cancel, step, on_row) -> ExperimentResult:
    dt = spec.actuator.dt
    built = {}
    for name in spec.controllers:
        cancel.check()
        built[name] = _controller_entry(controllers, name).factory(ctx)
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
    cols = condition_columns(spec)
    return ExperimentResult(spec, aggregate(raw, cols), raw, _fit_info(ctx), traces)


#: info keys of the fits a tracking run made, by Context fit name.
_FIT_KEYS = {
    "fit": "identification",
    "rate_fit": "rate_identification",
    "delay_fit": "delay_identification",
    "delay_rate_fit": "delay_rate_identification",
}


def _fit_info(ctx: Context) -> dict[str, Any]:
    """Summaries of the fits made, and ``info["delays"]``: the loop delay each delay-aware fit
    estimated, with its uncertainty (:func:`delay_summary`)."""
    info: dict[str, Any] = {}
    for name, key in _FIT_KEYS.items():
        if ctx.identified(name):
            info[key] = getattr(ctx, name).summary()
    delays: dict[str, dict[str, Any]] = {}
    for name, spec in (
        ("delay_fit", ctx.spec.delay_identification),
        ("delay_rate_fit", ctx.spec.delay_rate_identification),
    ):
        if ctx.identified(name):
            d = delay_summary(getattr(ctx, name))
            if name == "delay_rate_fit" and spec.delay is None:
                d["method"] = "from delay_identification"
                d["delay_uncertainty_s"] = delays.get("delay_identification", {}).get("delay_uncertainty_s")
            delays[_FIT_KEYS[name]] = d
    if delays:
        info["delays"] = delays
    return info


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


def _run_rate_identification(spec, ctx) -> ExperimentResult:
    rf = ctx.rate_fit
    info = {"rate_identification": rf.summary()}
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
