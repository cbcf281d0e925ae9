"""Files pihyst reads and writes: safe reading, data tables, the shipped data sets.

=======================  ==============================================================
``read_bytes``,          every file pihyst opens: regular files only, a size cap, strict JSON
``parse_json``
``read_table``,          measured records: tables with a time column, units, checks
``load_record``
``datasets``             the real records shipped with pihyst
``modelfile``            model files (sub-package: one codec per kind, atomic writes)
``export``               C headers and parameter CSV (sub-package)
=======================  ==============================================================

Implementation: ``_safe_read``, ``_tables``, ``_datasets``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from . import _datasets as datasets
    from ._safe_read import parse_json, read_bytes, read_json, read_text
    from ._tables import check_usable, column, load_record, read_table, time_column, unit_of

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = ["check_usable", "column", "datasets", "load_record", "parse_json", "read_bytes",
           "read_json", "read_table", "read_text", "time_column", "unit_of"]
