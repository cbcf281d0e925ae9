"""Lazy exports for the package ``__init__`` modules (PEP 562), so ``import pihyst`` costs little.

Importing SciPy's optimiser and signal tools, numba and pandas takes seconds; a command that
needs none of them (``pihyst --help``, reading a model file's keys) should not pay for them.
Each ``__init__`` therefore lists its public names once, as ordinary imports inside an
``if TYPE_CHECKING:`` block (type checkers, IDEs and readers see them as they are), and calls
:func:`attach`, which reads that block and imports a name's module at its first use::

    from typing import TYPE_CHECKING

    from .._lazy import attach

    if TYPE_CHECKING:
        from ._creep import Creep

    __getattr__, __dir__ = attach(__name__, __file__)

``from pihyst.model import Creep``, ``pihyst.model.Creep`` and ``dir(pihyst.model)`` then work
as with eager imports; the first use imports ``pihyst.model._creep`` and keeps the name in the
package's namespace, so later uses are plain look-ups. A sub-package or module of the package
that no import names (``pihyst.files.modelfile``) is imported on attribute access, as an eager
package would have done by importing it.
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.machinery
import importlib.util
import os
import sys
import threading
from collections.abc import Callable, Iterator
from types import ModuleType


def _lazy_block(tree: ast.Module) -> list[ast.ImportFrom]:
    """The ``from ... import ...`` statements of the module's top-level ``if TYPE_CHECKING:``."""
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            return [s for s in node.body if isinstance(s, ast.ImportFrom)]
    return []


def exports(package: str, source: str) -> dict[str, tuple[str, str | None]]:
    """Public name -> (absolute module, attribute or None for the module itself), from ``source``.

    ``from ._creep import Creep`` gives ``"Creep": ("pihyst.model._creep", "Creep")``; ``from .
    import _datasets as datasets`` gives ``"datasets": ("pihyst.files._datasets", None)``.
    """
    out: dict[str, tuple[str, str | None]] = {}
    parts = package.split(".")
    for node in _lazy_block(ast.parse(source)):
        base = ".".join(parts[: len(parts) - node.level + 1]) if node.level else ""
        module = ".".join(p for p in (base, node.module or "") if p)
        for alias in node.names:
            public = alias.asname or alias.name
            if node.module is None:  # ``from . import _datasets as datasets``: a module
                out[public] = (f"{module}.{alias.name}", None)
            else:
                out[public] = (module, alias.name)
    return out


def attach(package: str, init_file: str) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package ``package`` whose ``__init__`` is ``init_file``.

    Parameters
    ----------
    package : the package's ``__name__``.
    init_file : the package's ``__file__``; its ``if TYPE_CHECKING:`` imports are the lazy names.

    Returns
    -------
    tuple
        The module-level ``__getattr__`` and ``__dir__`` (PEP 562) to assign in the ``__init__``.
    """
    with open(init_file, encoding="utf-8") as f:
        names = exports(package, f.read())
    search = [os.path.dirname(init_file)]

    def __getattr__(name: str) -> object:
        namespace = sys.modules[package].__dict__
        if name in names:
            module_name, attribute = names[name]
            module = importlib.import_module(module_name)
            value = module if attribute is None else getattr(module, attribute)
        elif not name.startswith("__") and importlib.machinery.PathFinder.find_spec(
                f"{package}.{name}", search) is not None:
            # a sub-package or module on disk (never an old path of pihyst._compat, which warns)
            value = importlib.import_module(f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        namespace = sys.modules[package].__dict__
        return sorted(set(namespace) | set(names) | set(namespace.get("__all__", ())))

    return __getattr__, __dir__


_SCIPY_LOCK = threading.Lock()
#: Built by SciPy's first import of anything that uses arrays; once it is loaded, SciPy's
#: imports need nothing of :func:`import_module`.
_SCIPY_ARRAY_API = "scipy._lib._array_api"


def import_module(name: str) -> ModuleType:
    """:func:`importlib.import_module`, except that the first import of SciPy does not import
    the submodules that NumPy loads only on use (``numpy.f2py``, ``numpy.testing``, ...).

    SciPy 1.17 builds an array-API namespace of NumPy at its first import
    (``scipy._lib.array_api_compat.numpy``): it runs ``from numpy import *`` and reads every name
    of ``dir(numpy)``, and NumPy 2 lists its lazily loaded submodules in both, so each one is
    imported, ``numpy.f2py`` with ``charset_normalizer`` and every text encoding Python has
    among them: about 200 modules and a third of ``import scipy.optimize``'s time, in every
    process that fits. pihyst uses none of them. While SciPy's first import runs here, those
    names are left out of ``numpy.__all__`` and ``dir(numpy)``, and both are restored after it;
    the submodules still load as usual when anything uses them (``numpy.random`` and the like
    are attributes NumPy imports at first access). SciPy's array-API namespace then lacks them
    as attributes, which none of SciPy's functions reads (only SciPy's own tests do).

    A lock keeps two threads from doing this at once; a process that imported SciPy before
    pihyst did is left as it is. docs/architecture.md ("Start-up") has the figures.
    """
    if name.partition(".")[0] == "scipy" and _SCIPY_ARRAY_API not in sys.modules:
        with _SCIPY_LOCK, _numpy_submodules_unlisted():
            return importlib.import_module(name)
    return importlib.import_module(name)


@contextlib.contextmanager
def _numpy_submodules_unlisted() -> Iterator[None]:
    """NumPy's not yet imported submodules left out of ``numpy.__all__`` and ``dir(numpy)``
    inside the block (nothing is done when SciPy's array-API namespace is already loaded: it
    would not be built again)."""
    if _SCIPY_ARRAY_API in sys.modules:
        yield
        return
    import numpy

    namespace = vars(numpy)  # the module's own dict: dir() and ``import *`` read it
    names, dir_of = namespace.get("__all__"), namespace.get("__dir__")
    if not isinstance(names, list) or not callable(dir_of):
        yield
        return
    unloaded = {n for n in names if n not in namespace and f"numpy.{n}" not in sys.modules
                and importlib.util.find_spec(f"numpy.{n}") is not None}
    if not unloaded:
        yield
        return
    namespace["__all__"] = [n for n in names if n not in unloaded]
    namespace["__dir__"] = lambda: [n for n in dir_of() if n not in unloaded]
    try:
        yield
    finally:
        namespace["__all__"] = names
        namespace["__dir__"] = dir_of


class LazyModule:
    """A module imported at the first access of one of its attributes.

    For the heavy libraries a module uses in some of its functions only
    (``pd = LazyModule("pandas")`` in place of ``import pandas as pd``): importing the module
    then costs nothing, and ``pd.DataFrame`` imports pandas the first time it is looked up.
    Every attribute found is kept on the proxy, so later look-ups are plain attribute reads.
    """

    def __init__(self, name: str) -> None:
        self.__name = name

    def __getattr__(self, attribute: str) -> object:
        if attribute.startswith("__"):  # copy, pickle and doctest probe these; no import for them
            raise AttributeError(attribute)
        value = getattr(import_module(self.__name), attribute)
        setattr(self, attribute, value)
        return value

    def __repr__(self) -> str:
        state = "imported" if self.__name in sys.modules else "not imported yet"
        return f"<lazy module {self.__name!r} ({state})>"


def lazy_function(module: str, name: str) -> Callable:
    """``module.name``, a function imported at its first call.

    ``lfilter = lazy_function("scipy.signal", "lfilter")`` in place of ``from scipy.signal
    import lfilter``: the caller's module imports without importing ``scipy.signal`` (about a
    second), and every call after the first costs one dictionary look-up more than a direct call.
    """
    found: list[Callable] = []

    def call(*args, **kwargs):
        if not found:
            found.append(getattr(import_module(module), name))
        return found[0](*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"``{module}.{name}``, imported at its first call (see :mod:`pihyst._lazy`)."
    return call
