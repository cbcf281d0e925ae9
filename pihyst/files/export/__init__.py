"""Export of tuned models for controllers: C headers and parameter tables.

:func:`export_c` writes a self-contained C99 header (static data plus small portable step
functions, no allocation, no libm) that evaluates the model's inverse sample by sample, so a
tuned model runs in real-time firmware; for a forward model the forward step is included
too. There is one module per model kind, listed in :data:`C_EXPORTERS`:

- :mod:`pihyst.files.export.modified`: modified PI and its inverse (eq. 9-14);
- :mod:`pihyst.files.export.rate`: rate-dependent modified PI and its inverse (eq. 16-21);
- :mod:`pihyst.files.export.singular`: the singularity-free controller (eq. 22-33);

:mod:`pihyst.files.export.c_common` holds what they share, :mod:`pihyst.files.export.c_tare` the
re-zeroing of a tared model (:func:`pihyst.model.with_tare`, ``<prefix>_set_tare``) and
:mod:`pihyst.files.export.parameters` the CSV parameter table.
"""

from __future__ import annotations

from collections.abc import Callable

from ...errors import PihystError
from ...ill_conditioned._singularity_free import SingularityFreePI
from ...model._modified import InverseModifiedPI, ModifiedPI
from ...model._tare import TaredModel, untared
from ...rate._model import InverseRateDependentPI, RateDependentPI
from .c_common import c_array, c_double, c_kernels, check_prefix, header_close, header_open
from .modified import export_c_modified
from .parameters import parameters_csv, parameters_table
from .rate import export_c_rate
from .singular import export_c_header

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

#: The C exporter of each model class: ``fn(model, prefix, tare) -> header text`` (``tare``: a
#: :class:`pihyst.model.Tare` or None).
C_EXPORTERS: dict[type, Callable[..., str]] = {
    ModifiedPI: export_c_modified,
    InverseModifiedPI: export_c_modified,
    RateDependentPI: export_c_rate,
    InverseRateDependentPI: export_c_rate,
    SingularityFreePI: export_c_header,
}


def export_c(model, prefix: str = "pihyst") -> str:
    """A C header that evaluates ``model``'s inverse (the feedforward controller) per sample.

    Parameters
    ----------
    model : a model of one of the kinds in :data:`C_EXPORTERS` (or a subclass), or such a model
        with a tare (:func:`pihyst.model.with_tare`): its header then keeps the tare in the
        state, with ``<prefix>_set_tare(&st, gain, offset)`` to re-zero it at start-up.
        A model without a tare gives the header it always gave.
    prefix : C identifier prefix of every name in the header.

    Returns
    -------
    str
        The header text.

    Raises
    ------
    IllConditionedError
        For a model whose inverse does not exist.
    PihystError
        For forced (not-an-inverse) parameters, a bad prefix or a kind without C export.
    """
    prefix = check_prefix(prefix)
    base, tare = untared(model), (model.tare if isinstance(model, TaredModel) else None)
    for cls in type(base).__mro__:
        if cls in C_EXPORTERS:
            return C_EXPORTERS[cls](base, prefix, tare)
    raise PihystError(f"no C export for models of kind {getattr(base, 'kind', type(base).__name__)!r}")
