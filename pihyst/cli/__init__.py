"""The ``pihyst`` command line: ``fit``, ``apply``, ``invert``, ``export``, ``experiment``, ``bench``.

``main(argv)`` runs one command and returns its exit code. Implementation: ``_commands`` (the
parser and the model commands), ``_experiment`` (``pihyst experiment``), ``_speed`` (``pihyst
bench``, the speed benchmarks).
"""

from __future__ import annotations

from ._commands import main

__all__ = ["main"]
