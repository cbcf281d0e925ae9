"""The chapter's experiments as data (chapter section 5): the public names in one import.

A facade over the private modules that hold them, each with one idea:

``_trajectories``
    the desired trajectories (:class:`Sine`, :class:`Triangle`, :class:`MultiSine`,
    :class:`LinearMotion`, :class:`Sweep`, :class:`InnerLoops`) and :func:`build_trajectory`;
``_spec``
    :class:`ExperimentSpec` and its parts, :func:`spec_from_dict`;
``_runner``
    :class:`Context`, :class:`Cancelled`, :class:`ExperimentResult`, :func:`aggregate`;
``_chapter``
    the registry of the chapter's experiments and controllers, :func:`run_experiment`;
``_controllers``
    the controllers (:class:`NoModel`, :class:`RateIndependent`, :class:`RateDependent`,
    :class:`SingularityFree`);
``_table5``
    the Table 5 controllers (:class:`WithMapping`, :class:`WithoutMapping`,
    :class:`ExactInverseController`);
``_chapter_numbers``
    the chapter's reference numbers and :func:`chapter_comparison`;
``_background``
    background runs with progress and cancel (:func:`start`, :class:`RunHandle`);
``_live``
    small runs for an interactive view of one model: :func:`feedforward_controller`,
    :func:`live_tracking` (one run through the runner), :func:`compare_inverses`;
``_figures``
    the Plotly figures of results, :func:`tracking_figure` (Plotly comes with ``pihyst[workbench]``).
``_excitation``
    the designed identification record :func:`identification_excitation`
    (:class:`IdentificationExcitation`, its named :class:`Segment` windows).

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

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ..errors import ExperimentCancelled, ExperimentError
    from ._background import RunHandle, start
    from ._chapter import (
        CONTROLLERS3,
        FIG28_SIGNAL,
        TABLE2_SIGNAL,
        get_experiment,
        list_experiments,
        register_controller,
        register_experiment,
        run_experiment,
    )
    from ._chapter_numbers import CHAPTER_TABLE1, chapter_comparison, table5_comparison
    from ._controllers import (
        Controller,
        ControllerError,
        NoModel,
        RateDependent,
        RateIndependent,
        SingularityFree,
        desired_rate,
    )
    from ._excitation import (
        IdentificationExcitation,
        Segment,
        excitation_csv,
        excitation_design,
        identification_excitation,
    )
    from ._figures import tracking_figure, tracking_figure_dict
    from ._live import (
        InverseComparison,
        InverseRun,
        LiveTracking,
        compare_inverses,
        feedforward_controller,
        frozen_at_peak_rate,
        inverse_conditioning,
        live_tracking,
        periodic_signal,
    )
    from ._runner import FIGURE_COLUMNS, Cancelled, Context, ExperimentResult, aggregate, rate_records
    from ._spec import (
        KINDS,
        PROTOCOLS,
        ExperimentSpec,
        IdentificationSpec,
        RateIdentificationSpec,
        spec_from_dict,
    )
    from ._table5 import ExactInverseController, WithMapping, WithoutMapping
    from ._trajectories import (
        SIGNALS,
        InnerLoops,
        LinearMotion,
        MultiSine,
        Sine,
        Sweep,
        Triangle,
        build_trajectory,
        signal_from_dict,
        signal_to_dict,
    )

__getattr__, __dir__ = attach(__name__, __file__)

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
    "Controller",
    "ControllerError",
    "ExactInverseController",
    "ExperimentCancelled",
    "ExperimentError",
    "ExperimentResult",
    "ExperimentSpec",
    "IdentificationExcitation",
    "IdentificationSpec",
    "InnerLoops",
    "InverseComparison",
    "InverseRun",
    "LinearMotion",
    "LiveTracking",
    "MultiSine",
    "NoModel",
    "RateDependent",
    "RateIdentificationSpec",
    "RateIndependent",
    "RunHandle",
    "Segment",
    "Sine",
    "SingularityFree",
    "Sweep",
    "Triangle",
    "WithMapping",
    "WithoutMapping",
    "aggregate",
    "build_trajectory",
    "chapter_comparison",
    "compare_inverses",
    "desired_rate",
    "excitation_csv",
    "excitation_design",
    "feedforward_controller",
    "frozen_at_peak_rate",
    "get_experiment",
    "identification_excitation",
    "inverse_conditioning",
    "list_experiments",
    "live_tracking",
    "periodic_signal",
    "rate_records",
    "register_controller",
    "register_experiment",
    "run_experiment",
    "signal_from_dict",
    "signal_to_dict",
    "spec_from_dict",
    "start",
    "table5_comparison",
    "tracking_figure",
    "tracking_figure_dict",
]
