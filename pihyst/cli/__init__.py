"""The ``pihyst`` command line: fit, apply, invert, export, experiment, bench, warm and more.

``main(argv)`` runs one command and returns its exit code. Implementation: ``_commands`` (the
parser and the model commands), ``_experiment`` (``pihyst experiment``), ``_bench`` (``pihyst
bench``) and ``_speed`` (its measurements), ``_warm`` (``pihyst warm``, numba's cache).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._commands import main

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = ["main"]
