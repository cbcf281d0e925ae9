"""Export of tuned models for controllers: C headers and parameter tables.

:func:`export_c` writes a self-contained C99 header (static data plus small portable step
functions, no allocation, no libm) that evaluates the model's inverse sample by sample, so a
tuned model runs in real-time firmware; for a forward model the forward step is included
too. There is one module per model kind, listed in :data:`C_EXPORTERS`:

- :mod:`pihyst.files.export.modified`: modified PI and its inverse (eq. 9-14);
- :mod:`pihyst.files.export.rate`: rate-dependent modified PI and its inverse (eq. 16-21);
- :mod:`pihyst.files.export.singular`: the singularity-free controller (eq. 22-33);

:mod:`pihyst.files.export.dispatch` holds :func:`export_c` and :data:`C_EXPORTERS`,
:mod:`pihyst.files.export.c_common` what they share, :mod:`pihyst.files.export.c_tare` the
re-zeroing of a tared model (:func:`pihyst.model.with_tare`, ``<prefix>_set_tare``) and
:mod:`pihyst.files.export.parameters` the CSV parameter table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from .c_common import c_array, c_double, c_kernels, header_close, header_open
    from .c_common import check_prefix as check_prefix  # importable here, not in __all__
    from .dispatch import C_EXPORTERS, export_c
    from .modified import export_c_modified
    from .parameters import parameters_csv, parameters_table
    from .rate import export_c_rate
    from .singular import export_c_header

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "C_EXPORTERS",
    "c_array",
    "c_double",
    "c_kernels",
    "export_c",
    "export_c_header",
    "export_c_modified",
    "export_c_rate",
    "header_close",
    "header_open",
    "parameters_csv",
    "parameters_table",
]
