"""The chapter's experiments and controllers: the one explicit registry.

:data:`CONTROLLERS` lists every controller experiments can name and :data:`EXPERIMENTS` every
named experiment: ``identification`` (Fig. 10), ``rate-identification`` (Fig. 11), ``table1``
(Table 1, Fig. 13-14), ``table2`` (Table 2, Fig. 15), ``fig28`` and ``table5`` (Table 5,
section 7.2). Nothing registers itself on import; :func:`register_controller` and
:func:`register_experiment` add a caller's own. :func:`run_experiment` runs a specification
with these controllers (:func:`pihyst.experiments._runner.run`).

``table1``, ``table2`` and ``fig28`` run the chapter's controllers (``rate-independent`` and
``rate-dependent``, identified as pure hysteresis as in the chapter) beside the delay-aware
``rate-independent + delay`` and ``rate-dependent + delay``: the same model classes identified
by ``spec.delay_identification`` / ``spec.delay_rate_identification`` (records with inner loops
and, for the rate-independent model, a 0.5-25 Hz sweep; the loop delay estimated from them,
``delay="auto"``, and creep, ``creep="auto"``), whose inverses drive the desired trajectory
advanced by the delay (the causal predictor of :func:`pihyst.model.predict_ahead`, no preview).
``table5`` adds ``rate-independent + delay`` beside its three (:mod:`pihyst.experiments`). The
estimated delays are in ``result.info["delays"]``.

Examples
--------
>>> from pihyst.experiments import get_experiment, run_experiment
>>> from pihyst.experiments import Sine
>>> spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
...                                         protocols=("steady",), duration_s=1.0)
>>> result = run_experiment(spec)
>>> bool(0.8 < result.table["rmse_um"].iloc[0] < 1.6)
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import ExperimentError
from . import _controllers as _ctl
from . import _table5 as table5
from ._runner import Context, ControllerEntry, ExperimentResult, run
from ._spec import ExperimentSpec
from ._trajectories import MultiSine, Sine

__all__ = [
    "CONTROLLERS",
    "CONTROLLERS3",
    "CONTROLLERS5",
    "EXPERIMENTS",
    "FIG28_SIGNAL",
    "TABLE2_SIGNAL",
    "ExperimentEntry",
    "get_experiment",
    "list_experiments",
    "register_controller",
    "register_experiment",
    "run_experiment",
]


@dataclass(frozen=True)
class ExperimentEntry:
    """A named experiment: ``factory()`` returns its :class:`~pihyst.experiments.ExperimentSpec`."""

    factory: Callable[[], ExperimentSpec]
    description: str = ""


# --------------------------------------------------------------------------------------------
# Controllers


def _no_model(ctx: Context):
    return _ctl.NoModel(ctx.gain_um_per_v)


def _rate_independent(ctx: Context):
    return _ctl.RateIndependent(ctx.model, ctx.gain_um_per_v)


def _rate_dependent(ctx: Context):
    return _ctl.RateDependent(
        ctx.rate_model, ctx.gain_um_per_v, rate=ctx.spec.rate_identification.inverse_rate
    )


def _rate_independent_delay(ctx: Context):
    return _ctl.RateIndependent(
        ctx.delay_model, ctx.gain_um_per_v, name="rate-independent + delay",
        predictor=ctx.spec.delay_predictor,
    )


def _rate_dependent_delay(ctx: Context):
    return _ctl.RateDependent(
        ctx.delay_rate_model,
        ctx.gain_um_per_v,
        rate=ctx.spec.delay_rate_identification.inverse_rate,
        name="rate-dependent + delay",
        predictor=ctx.spec.delay_predictor,
    )


def _without_mapping(ctx: Context):
    return table5.WithoutMapping(ctx.model, ctx.gain_um_per_v)


def _with_mapping(ctx: Context):
    return table5.WithMapping(ctx.model, ctx.gain_um_per_v)


def _exact_inverse(ctx: Context):
    full_range_um = ctx.spec.actuator.dac_range_v[1] * ctx.gain_um_per_v
    return table5.ExactInverseController(ctx.model, ctx.gain_um_per_v, full_range_um)


#: Every controller experiments can name, with what it needs identified.
CONTROLLERS: dict[str, ControllerEntry] = {
    "no-model": ControllerEntry(_no_model),
    "rate-independent": ControllerEntry(_rate_independent, ("model",)),
    "rate-dependent": ControllerEntry(_rate_dependent, ("rate_model",)),
    "rate-independent + delay": ControllerEntry(_rate_independent_delay, ("delay_model",)),
    "rate-dependent + delay": ControllerEntry(_rate_dependent_delay, ("delay_rate_model",)),
    "without mapping": ControllerEntry(_without_mapping, ("model",)),
    "with mapping": ControllerEntry(_with_mapping, ("model",)),
    "exact inverse": ControllerEntry(_exact_inverse, ("model",)),
}


# --------------------------------------------------------------------------------------------
# Experiments

CONTROLLERS3 = ("no-model", "rate-independent", "rate-dependent")
#: The chapter's three controllers, then the delay-aware two (identified with the loop delay).
CONTROLLERS5 = (*CONTROLLERS3, "rate-independent + delay", "rate-dependent + delay")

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


def _identification() -> ExperimentSpec:
    return ExperimentSpec(
        "identification",
        kind="identification",
        description="Fig. 10: modified PI fit, 10 Hz 12.5 um p-p (10 play, 4 dead-zone)",
    )


def _rate_identification() -> ExperimentSpec:
    return ExperimentSpec(
        "rate-identification",
        kind="rate-identification",
        description="Fig. 11: slopes against rate, 25-750 um/s triangles",
    )


def _table1() -> ExperimentSpec:
    return ExperimentSpec(
        "table1",
        signals=tuple(Sine(f) for f in (1.0, 4.0, 7.0, 10.0, 13.0, 16.0, 19.0)),
        controllers=CONTROLLERS5,
        repeats=3,
        description="Table 1: 12.5 um p-p sinusoids 1-19 Hz, the chapter's three controllers and "
        "two delay-aware ones, 3 repeats",
    )


def _table2() -> ExperimentSpec:
    return ExperimentSpec(
        "table2",
        signals=(TABLE2_SIGNAL,),
        controllers=CONTROLLERS5,
        repeats=7,
        description="Table 2: modulated 1, 10, 19 Hz profile, the chapter's three controllers and "
        "two delay-aware ones, 7 repeats",
    )


def _fig28() -> ExperimentSpec:
    return ExperimentSpec(
        "fig28",
        signals=(FIG28_SIGNAL,),
        controllers=CONTROLLERS5,
        repeats=3,
        description="Fig. 28: non-periodic superposition of sinusoids, chapter and delay-aware controllers",
    )


#: Every named experiment, with its one-line description for listings.
EXPERIMENTS: dict[str, ExperimentEntry] = {
    "identification": ExperimentEntry(
        _identification, "Fig. 10: modified PI fit, 10 Hz 12.5 um p-p sinusoid (10 play, 4 dead-zone)"
    ),
    "rate-identification": ExperimentEntry(
        _rate_identification, "Fig. 11: PI slopes against actuation rate from 25-750 um/s triangles"
    ),
    "table1": ExperimentEntry(
        _table1, "Table 1: 12.5 um p-p sinusoids at 1-19 Hz, chapter and delay-aware controllers, 3 repeats"
    ),
    "table2": ExperimentEntry(
        _table2, "Table 2: modulated 1+10+19 Hz nonstationary profile, chapter and delay-aware, 7 repeats"
    ),
    "fig28": ExperimentEntry(
        _fig28, "Fig. 28: non-periodic superposition of five sinusoids, chapter and delay-aware controllers"
    ),
    "table5": ExperimentEntry(table5.table5_spec, table5.TABLE5_DESCRIPTION),
}


# --------------------------------------------------------------------------------------------
# Registering more, looking up and running


def register_controller(name: str, factory: Callable[[Any], Any], *, requires: Sequence[str] = ()) -> None:
    """Make a controller available to experiments by name (added to :data:`CONTROLLERS`).

    Parameters
    ----------
    name : str
        The name experiments use (``ExperimentSpec.controllers``).
    factory : callable
        ``factory(context) -> Controller``; ``context`` (:class:`~pihyst.experiments.Context`) has
        ``actuator``, ``gain_um_per_v``, ``model`` (the identified :class:`~pihyst.ModifiedPI`),
        ``fit`` (its FitResult), ``rate_model`` and ``rate_fit``, and the delay-aware
        ``delay_model``, ``delay_fit``, ``delay_rate_model``, ``delay_rate_fit`` (each
        identified on first use).
    requires : sequence of str
        Which of :data:`pihyst.experiments._runner.REQUIREMENTS` the factory uses (for progress planning).
    """
    CONTROLLERS[name] = ControllerEntry(factory, tuple(requires))


def register_experiment(name: str, factory: Callable[[], ExperimentSpec], *, description: str = "") -> None:
    """Register a named experiment (added to :data:`EXPERIMENTS`).

    Parameters
    ----------
    name : str
        The experiment's name (non-empty).
    factory : callable
        ``factory()`` returns its :class:`~pihyst.experiments.ExperimentSpec`.
    description : str
        One line for listings.
    """
    if not isinstance(name, str) or not name:
        raise ExperimentError(f"an experiment name must be a non-empty string; got {name!r}")
    EXPERIMENTS[name] = ExperimentEntry(factory, description)


def list_experiments() -> dict[str, str]:
    """Registered experiment names with their one-line descriptions."""
    return {name: entry.description for name, entry in EXPERIMENTS.items()}


def get_experiment(name: str, *, seed: int | None = None, repeats: int | None = None) -> ExperimentSpec:
    """The specification of a registered experiment, optionally with another seed or repeats.

    Parameters
    ----------
    name : str
        A name from :func:`list_experiments`.
    seed, repeats : int, optional
        Replace the experiment's root seed or runs per condition.

    Returns
    -------
    ExperimentSpec
    """
    if name not in EXPERIMENTS:
        raise ExperimentError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    spec = EXPERIMENTS[name].factory()
    changes = {}
    if seed is not None:
        changes["seed"] = seed
    if repeats is not None:
        changes["repeats"] = repeats
    return spec.replace(**changes) if changes else spec


def run_experiment(
    spec: ExperimentSpec,
    *,
    on_progress: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> ExperimentResult:
    """Run an experiment to its table with the registered controllers (:data:`CONTROLLERS`).

    Parameters
    ----------
    spec : ExperimentSpec
    on_progress : callable, optional
        ``on_progress(done, total)`` after every step (an identification record or a run).
    on_row : callable, optional
        ``on_row(row)`` with each run's row as soon as it is done (partial results).
    should_stop : callable, optional
        Polled between steps (each a fraction of a second); when it returns true the run
        stops with :class:`~pihyst.errors.ExperimentCancelled`.

    Returns
    -------
    ExperimentResult
    """
    return run(spec, CONTROLLERS, on_progress=on_progress, on_row=on_row, should_stop=should_stop)
