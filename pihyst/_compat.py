"""Old module paths of pihyst, kept importable with a deprecation warning.

Until version 0.2 the library was 42 flat modules (``pihyst.identification_auto``,
``pihyst.singular``, ``pihyst.rate_model`` ...). They now live in sub-packages by concept; an
import of an old path still works, warns once with the new place, and gives the same module
object, so code written against 0.1 keeps running while it is updated. The map is
:data:`MOVED`; the public names (``pihyst.fit``, ``pihyst.ModifiedPI``, ``pihyst.load`` ...) never
moved.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module path -> new module path
MOVED = {
    "pihyst.alignment": "pihyst.identification._alignment",
    "pihyst.background": "pihyst.experiments._background",
    "pihyst.bench": "pihyst.cli._speed",
    "pihyst.chapter": "pihyst.experiments._chapter",
    "pihyst.chapter_tables": "pihyst.experiments._chapter_numbers",
    "pihyst.cli_experiment": "pihyst.cli._experiment",
    "pihyst.conditioning": "pihyst.ill_conditioned._conditioning",
    "pihyst.controllers": "pihyst.experiments._controllers",
    "pihyst.creep": "pihyst.model._creep",
    "pihyst.data": "pihyst.files._tables",
    "pihyst.datasets": "pihyst.files._datasets",
    "pihyst.delay": "pihyst.model._delay",
    "pihyst.exact_inverse": "pihyst.ill_conditioned._exact_inverse",
    "pihyst.experiment_spec": "pihyst.experiments._spec",
    "pihyst.export": "pihyst.files.export",
    "pihyst.figures": "pihyst.experiments._figures",
    "pihyst.fit_result": "pihyst.identification._result",
    "pihyst.fit_solver": "pihyst.identification._solver",
    "pihyst.identification_auto": "pihyst.identification._auto",
    "pihyst.identification_delay": "pihyst.identification._delay",
    "pihyst.io": "pihyst.files._safe_read",
    "pihyst.kernels": "pihyst.model._kernels",
    "pihyst.model_delay": "pihyst.model._delay_state",
    "pihyst.modelfile": "pihyst.files.modelfile",
    "pihyst.operators": "pihyst.model._operators",
    "pihyst.outputs": "pihyst.files._outputs",
    "pihyst.rate_identification": "pihyst.rate._fit",
    "pihyst.rate_kernels": "pihyst.rate._kernels",
    "pihyst.rate_model": "pihyst.rate._model",
    "pihyst.recording": "pihyst.actuator._recording",
    "pihyst.runner": "pihyst.experiments._runner",
    "pihyst.signals": "pihyst.experiments._trajectories",
    "pihyst.singular": "pihyst.ill_conditioned._singularity_free",
    "pihyst.table5": "pihyst.experiments._table5",
    "pihyst.teaching": "pihyst.ill_conditioned._teaching_examples",
}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path=None, target=None):
        if fullname in MOVED or any(fullname.startswith(old + ".") for old in _PACKAGES):
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def __init__(self):
        self._specs = {}

    def create_module(self, spec):
        name = spec.name
        new = MOVED.get(name) or next(MOVED[o] + name[len(o):] for o in _PACKAGES if name.startswith(o + "."))
        public = ".".join(p for p in new.split(".") if not p.startswith("_")) if "._" in new else new
        warnings.warn(f"{name} moved: import its names from {public} (the old path goes in 0.3)",
                      DeprecationWarning, stacklevel=2)
        module = importlib.import_module(new)
        self._specs[name] = module.__spec__  # the import system overwrites it; restored below
        return module

    def exec_module(self, module):
        for name, spec in list(self._specs.items()):
            if module.__spec__ is not None and module.__spec__.name == name:
                module.__spec__ = spec
                del self._specs[name]


_PACKAGES = ("pihyst.modelfile", "pihyst.export")


def install() -> None:
    """Put the alias finder on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())  # before any finder that could see a stale copy
