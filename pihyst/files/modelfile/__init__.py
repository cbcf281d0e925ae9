"""Model files: plain, human-readable JSON with a format name and a version.

Minimal shape (every kind adds its own keys beside these)::

    {"format": "pihyst-model", "version": 1, "kind": "modified-pi",
     "play": {"r": [...], "w": [...], "y0": [...]},
     "saturation": {"d": [...], "w": [...]},
     "dt": 0.001, "units": {"input": "um", "output": "um"},
     "offset": {"input": 0.0, "output": 0.0}}

Every kind may add ``"tare": {"gain": g, "offset": o}``, the re-zeroing of the model's output
(:mod:`pihyst.model._tare`): a forward model outputs ``g * model(x) + o``, a controller is driven by
``(z - o) / g``; absent, the model has no tare (files written before it load unchanged).

``units`` and ``offset`` name the input and output of the file's own kind: for
``inverse-modified-pi`` the input is the desired actuator output z. Every kind and its
codec is listed in :data:`pihyst.files.modelfile.codecs.KINDS`; loading validates everything and
raises :class:`~pihyst.errors.ModelFileError` with a message that says what to fix. Keys are
strict at every level (:func:`~pihyst.files.modelfile.format.check_keys`): an unknown or misspelt key
is refused with its name and the known keys, never ignored.

The package has three parts: :mod:`~pihyst.files.modelfile.format` (the document and its shared
keys), :mod:`~pihyst.files.modelfile.codecs` (one codec per kind) and
:mod:`~pihyst.files.modelfile.files` (documents, text and files).
"""

from typing import TYPE_CHECKING

from ..._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from .codecs import KINDS, Codec
    from .files import (
        MAX_FILE_BYTES,
        dumps,
        kinds,
        load,
        loads,
        model_from_dict,
        model_to_dict,
        save,
        write_atomic,
    )
    from .format import (
        COMMON_KEYS,
        FORMAT,
        VERSION,
        check_keys,
        common_fields,
        common_kwargs,
        number,
        numbers,
        section,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "COMMON_KEYS",
    "FORMAT",
    "KINDS",
    "MAX_FILE_BYTES",
    "VERSION",
    "Codec",
    "check_keys",
    "common_fields",
    "common_kwargs",
    "dumps",
    "kinds",
    "load",
    "loads",
    "model_from_dict",
    "model_to_dict",
    "number",
    "numbers",
    "save",
    "section",
    "write_atomic",
]
