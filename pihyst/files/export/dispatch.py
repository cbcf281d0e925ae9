"""The C exporter of each model kind, and :func:`export_c`, which picks it for a model.

Re-exported by :mod:`pihyst.files.export`; kept apart from the package's ``__init__`` so that
importing a light part of the package (:mod:`pihyst.files.export.text`) does not import every
model class.
"""

from __future__ import annotations

from collections.abc import Callable

from ...errors import PihystError
from ...ill_conditioned._singularity_free import SingularityFreePI
from ...model._modified import InverseModifiedPI, ModifiedPI
from ...model._tare import TaredModel, untared
from ...rate._model import InverseRateDependentPI, RateDependentPI
from .c_common import check_prefix
from .modified import export_c_modified
from .rate import export_c_rate
from .singular import export_c_header

__all__ = ["C_EXPORTERS", "export_c"]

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
