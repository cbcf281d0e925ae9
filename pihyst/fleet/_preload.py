"""What every worker of the default pool has loaded before its first task: the fork server's preload.

:func:`pihyst.fleet.local_executor` starts its workers from a fork server that imports this
module once; each worker is a fork of that server, so it starts with what the import did:

- the modules a fit and an experiment use (NumPy, SciPy's ``optimize`` and ``signal``, pandas,
  the identification, model-file and experiment modules), which pihyst's packages import only
  at first use (pihyst/_lazy.py) and a fresh worker would otherwise import at its first task;
- numba's compiled kernels of a fit, from one fit of a short synthetic record (loaded from
  numba's on-disk cache, or compiled into it when the cache is cold: then once, here, rather
  than once in every worker).

Without it every worker spent one to two seconds of CPU on these before its first record, in every
batch, which is time a second core cannot share (docs/fleets.md). The warm-up changes no result:
a fit computes the same numbers whether its kernels were loaded before or at its call.

Importing this module runs the warm-up (about a second); nothing but the fork server imports it.
A warm-up that fails leaves the workers to load what they need themselves, as before.
"""

from __future__ import annotations

import importlib
import warnings

__all__ = ["MODULES", "WARM", "warm"]

#: The modules imported before the warm-up (the lazy packages' heavy parts).
MODULES = (
    "numpy", "scipy.optimize", "pandas", "pihyst.identification._fit",
    "pihyst.files._tables", "pihyst.files.modelfile", "pihyst.experiments._runner",
    "pihyst.fleet._batch", "pihyst.fleet._sweep",
)  # fmt: skip


def warm() -> bool:
    """Import :data:`MODULES` and fit one short synthetic record; whether it all worked."""
    try:
        for name in MODULES:
            importlib.import_module(name)
        import numpy as np

        from ..model import ModifiedPI
        from ._batch import FitOptions, fit_one

        t = np.arange(3000) * 1e-3
        x = 6.0 - 6.0 * np.cos(2 * np.pi * 2.0 * t) * np.exp(-0.3 * t)
        truth = ModifiedPI(r=np.linspace(0.0, 5.0, 5), w=np.array([0.6, 0.12, 0.1, 0.08, 0.05]),
                           d=np.array([0.0, 4.0]), ws=np.array([1.0, -0.05]))
        data = "x,z\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(x, truth(x), strict=True))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            row = fit_one("warm-up", data.encode(), FitOptions({"input_col": "x", "output_col": "z",
                                                                "dt": 1e-3}, {"n_play": 5}))
        return row.get("status") == "ok"
    except Exception:  # a failed warm-up only means that the workers warm up themselves
        return False


#: Whether the warm-up of this process worked (it ran at import).
WARM = warm()
