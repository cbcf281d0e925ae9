"""numba's ``njit`` for pihyst's kernels, and a record of the kernels compiled in this process.

Every compiled kernel of pihyst is an ``@njit(cache=True)`` function: the first call with new
argument types compiles it (seconds) and writes the machine code to numba's on-disk cache, next
to the module (``__pycache__``) or, where that is not writable, in the user's cache folder; later
processes load it from there in milliseconds. A cold cache (a fresh install, a new numba, another
CPU) therefore makes the first fit or run of a model wait for compilation. ``pihyst warm`` runs
every kernel once after install, and the command line reports a cold cache instead of being
silently slow (``pihyst: compiling kernels (first run, N s)``, from :func:`compiled`).

The record comes from numba's own ``numba:compile`` event, which fires only when a kernel is
really compiled (a kernel loaded from the cache fires nothing). Importing this module imports
numba, and the part of SciPy numba loads at its first kernel (below); only the kernel modules
import it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from numba import njit
from numba.core import event

from ._lazy import import_module

# numba imports scipy.linalg.cython_blas (its BLAS for np.dot and the like) the first time it
# loads or compiles any kernel, so every process that runs one imports SciPy there. Importing it
# here instead, through pihyst's import_module, keeps SciPy's first import from importing NumPy's
# unused submodules (pihyst/_lazy.py); numba then finds it imported.
try:
    import_module("scipy.linalg.cython_blas")
except ImportError:  # pragma: no cover - SciPy is a dependency; numba runs without it
    pass

__all__ = ["Compiled", "compiled", "njit"]


@dataclass(frozen=True)
class Compiled:
    """The kernels compiled in this process so far.

    A frozen record rather than a named tuple: a tuple's ``count`` is its method, which a field
    of that name would shadow.
    """

    #: compilations (one per kernel and argument types), nested ones included
    count: int
    #: wall-clock seconds spent compiling (nested compilations counted once, in their caller)
    seconds: float


class _Listener(event.Listener):
    """Counts pihyst's compilations and times the outermost ones."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._depth = 0
        self._started = 0.0
        self.count = 0
        self.seconds = 0.0

    @staticmethod
    def _ours(ev: event.Event) -> bool:
        dispatcher = (ev.data or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        return module.split(".")[0] == "pihyst"

    def on_start(self, ev: event.Event) -> None:
        if self._ours(ev):
            with self._lock:
                if self._depth == 0:
                    self._started = time.perf_counter()
                self._depth += 1
                self.count += 1

    def on_end(self, ev: event.Event) -> None:
        if self._ours(ev):
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    self.seconds += time.perf_counter() - self._started


_LISTENER = _Listener()
event.register("numba:compile", _LISTENER)


def compiled() -> Compiled:
    """The kernels compiled in this process so far (0 when all came from numba's cache).

    Returns
    -------
    Compiled
        ``count`` compilations and the ``seconds`` they took; the difference of two calls is
        what happened between them.
    """
    with _LISTENER._lock:
        return Compiled(_LISTENER.count, _LISTENER.seconds)
