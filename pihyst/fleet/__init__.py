"""Fleets and sweeps: many records fitted, many experiments run, on any executor.

==========================  ==============================================================
``fit_batch``               one model file per record and a summary table (CSV, JSON);
                            resumable, a bad record named in its row
``FitOptions``              the columns and fit options of every record of a batch
``fit_one``                 the work of one record (bytes in, summary row and model out)
``SweepSpec``               an experiment specification with grids or random samples of
                            its parameters (``load_sweep`` reads one from JSON)
``run_sweep``               every point of a sweep to one tidy table (one row per run),
                            streamed to its journal ``SWEEP_JOURNAL``; resumable
``sweep_figure``            the spread of the rmse over a sweep (Plotly)
``local_executor``          the default executor: a local process pool
``InlineExecutor``          a serial executor (each task runs when submitted)
``read_result_table``       a batch summary or sweep table read back (for plotting)
==========================  ==============================================================

Both :func:`fit_batch` and :func:`run_sweep` take any :class:`concurrent.futures.Executor`
(``executor=``): the default local process pool, or a Dask cluster's
``distributed.Client(...).get_executor()`` (the optional extra ``pihyst[distributed]``). The
results are the same, bit for bit, whichever runs them. See docs/fleets.md.

Implementation: ``_batch``, ``_sweep``, ``_sweep_out`` (the sweep's journal and the files
built from it a row at a time), ``_executors`` (the default pool, the bounded queue),
``_preload`` (what the pool's fork server loads before it forks a worker), ``_table``.

Examples
--------
>>> from pihyst.fleet import SweepSpec
>>> from pihyst.experiments import get_experiment
>>> doc = get_experiment("table1").to_dict()
>>> doc["sweep"] = {"grid": {"actuator.load_kg": [0.0, 0.05], "controllers": ["no-model"]}}
>>> SweepSpec.from_dict(doc).size
2
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._batch import JOURNAL, SUMMARY_COLUMNS, BatchResult, FitOptions, fit_batch, fit_one, read_journal
    from ._executors import InlineExecutor, default_jobs, local_executor
    from ._sweep import SweepResult, SweepSpec, load_sweep, run_point, run_sweep, sweep_figure
    from ._sweep_out import JOURNAL as SWEEP_JOURNAL
    from ._table import numeric_columns, read_result_table

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "JOURNAL",
    "SUMMARY_COLUMNS",
    "SWEEP_JOURNAL",
    "BatchResult",
    "FitOptions",
    "InlineExecutor",
    "SweepResult",
    "SweepSpec",
    "default_jobs",
    "fit_batch",
    "fit_one",
    "load_sweep",
    "local_executor",
    "numeric_columns",
    "read_journal",
    "read_result_table",
    "run_point",
    "run_sweep",
    "sweep_figure",
]
