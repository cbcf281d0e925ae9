"""The chapter's experiments as data (chapter section 5): the public names in one import.

A facade over the modules that hold them, each with one idea:

:mod:`pihyst.signals`
    the desired trajectories (:class:`Sine`, :class:`Triangle`, :class:`MultiSine`,
    :class:`~pihyst.signals.LinearMotion`) and :func:`build_trajectory`;
:mod:`pihyst.experiment_spec`
    :class:`ExperimentSpec` and its parts, :func:`spec_from_dict`;
:mod:`pihyst.runner`
    :class:`Context`, :class:`Cancelled`, :class:`ExperimentResult`, :func:`aggregate`;
:mod:`pihyst.chapter`
    the registry of the chapter's experiments and controllers, :func:`run_experiment`;
:mod:`pihyst.chapter_tables`
    the chapter's reference numbers and :func:`chapter_comparison`;
:mod:`pihyst.figures`
    the Plotly figures of results.

Examples
--------
>>> from pihyst.experiments import Sine, get_experiment, run_experiment
>>> spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
...                                         protocols=("steady",), duration_s=1.0)
>>> result = run_experiment(spec)
>>> bool(0.8 < result.table["rmse_um"].iloc[0] < 1.6)
True
"""

from __future__ import annotations

from .chapter import (
    CONTROLLERS3,
    FIG28_SIGNAL,
    TABLE2_SIGNAL,
    get_experiment,
    list_experiments,
    register_controller,
    register_experiment,
    run_experiment,
)
from .chapter_tables import CHAPTER_TABLE1, chapter_comparison
from .errors import ExperimentCancelled, ExperimentError
from .experiment_spec import (
    KINDS,
    PROTOCOLS,
    ExperimentSpec,
    IdentificationSpec,
    RateIdentificationSpec,
    spec_from_dict,
)
from .runner import FIGURE_COLUMNS, Cancelled, Context, ExperimentResult, aggregate, rate_records
from .signals import SIGNALS, MultiSine, Sine, Triangle, build_trajectory, signal_from_dict, signal_to_dict

__all__ = [
    "CHAPTER_TABLE1",
    "CONTROLLERS3",
    "FIG28_SIGNAL",
    "FIGURE_COLUMNS",
    "KINDS",
    "PROTOCOLS",
    "SIGNALS",
    "TABLE2_SIGNAL",
    "Cancelled",
    "Context",
    "ExperimentCancelled",
    "ExperimentError",
    "ExperimentResult",
    "ExperimentSpec",
    "IdentificationSpec",
    "MultiSine",
    "RateIdentificationSpec",
    "Sine",
    "Triangle",
    "aggregate",
    "build_trajectory",
    "chapter_comparison",
    "get_experiment",
    "list_experiments",
    "rate_records",
    "register_controller",
    "register_experiment",
    "run_experiment",
    "signal_from_dict",
    "signal_to_dict",
    "spec_from_dict",
]
