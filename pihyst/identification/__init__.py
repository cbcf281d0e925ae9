"""Identification from measured records (chapter section 3.3, eq. 10).

==================  ================================================================
``fit``              least-squares identification of a modified PI model, with the loop
                     delay, creep, offset, skip, hold-out and initial state
``FitResult``        what ``fit`` returns: model, errors, residuals, report
``align``            the lag between a record's input and output (eq. 10's alignment)
``auto_skip``        the automatic start-up skip rule
``scan_delay``       the delay search
==================  ================================================================

Implementation: ``_fit`` (the stages of ``fit``), ``_solver`` (the least-squares solvers),
``_result``, ``_alignment``, ``_auto`` (automatic rules), ``_delay`` (the delay search).
"""

from __future__ import annotations

from ._alignment import align, parse_lag
from ._auto import auto_skip, excitation_period
from ._delay import scan_delay
from ._fit import FitResult, fit
from ._solver import single_thread_blas

__all__ = ["FitResult", "align", "auto_skip", "excitation_period", "fit", "parse_lag", "scan_delay",
           "single_thread_blas"]
