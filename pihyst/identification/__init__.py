"""Identification from measured records (chapter section 3.3, eq. 10).

==================  ================================================================
``fit``              least-squares identification of a modified PI model, with the loop
                     delay, creep, offset, skip, hold-out and initial state, from one
                     record or several jointly
``Record``           one measured record (input, output, sample period, name, skip)
``FitResult``        what ``fit`` returns: model, errors, residuals, report
``RecordFit``        one record's figures in a joint fit
``FitWarning``       a named warning of an automatic rule (``FitResult.warnings``)
``Operators``, ...   the option groups ``fit`` takes: ``Operators``, ``Solver``,
                     ``DelayOptions``, ``CreepOptions``, ``Window``, ``Offsets``
``align``            the lag between a record's input and output (eq. 10's alignment)
``auto_skip``        the automatic start-up skip rule
``scan_delay``       the delay search
==================  ================================================================

Implementation: ``_fit`` (the stages of ``fit``), ``_problem`` (the records of one fit and the
stages on them), ``_options`` (the option groups), ``_record``, ``_solver`` (the least-squares
solvers), ``_result``, ``_alignment``, ``_auto`` (automatic rules), ``_delay`` (the delay search).
See docs/identification.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._alignment import align, parse_lag
    from ._auto import auto_skip, excitation_period
    from ._delay import scan_delay
    from ._fit import FitResult, fit
    from ._options import CreepOptions, DelayOptions, Offsets, Operators, Solver, Window
    from ._record import Record
    from ._result import RecordFit
    from ._rules import FitWarning
    from ._solver import single_thread_blas
    from ._validation import Score, rezero_on_window, score, scored_from

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = ["CreepOptions", "DelayOptions", "FitResult", "FitWarning", "Offsets", "Operators", "Record",
           "RecordFit", "Score", "Solver", "Window", "align", "auto_skip", "excitation_period", "fit",
           "parse_lag", "rezero_on_window", "scan_delay", "score", "scored_from", "single_thread_blas"]
