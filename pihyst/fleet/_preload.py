"""What every worker of the default pool has loaded before its first task: the fork server's preload.

:func:`pihyst.fleet.local_executor` starts its workers from a fork server that imports this
module once; each worker is a fork of that server, so it starts with what the import did:

- the modules its task uses (:data:`MODULES`: NumPy, SciPy's ``optimize``, pandas, the
  identification and model-file modules, and the batch's or the experiments' own), which
  pihyst's packages import only at first use (pihyst/_lazy.py) and a fresh worker would
  otherwise import at its first task (a later pool of the same process with the other task
  imports the rest in its workers);
- numba's compiled kernels of the real task, loaded from numba's on-disk cache (or compiled
  into it when the cache is cold: then once, here, rather than once in every worker). The
  warm-up runs the task's own function, :func:`~pihyst.fleet.fit_one` or
  :func:`~pihyst.fleet.run_point`, with the task's own options: the batch's
  :class:`~pihyst.fleet.FitOptions` on a short synthetic record (with a loop delay and creep,
  so that the fit's automatic delay and creep stages run their kernels), or the sweep's first
  point on a shorter run. The caller names the task in the environment variable
  ``PIHYST_FLEET_WARMUP`` when it starts the fork server
  (:func:`pihyst.fleet._executors.warm_spec`); without it, the fit's default options.

Without it every worker spent one to two seconds of CPU on these before its first record, in every
batch, which is time a second core cannot share (docs/fleets.md). The warm-up changes no result:
a fit computes the same numbers whether its kernels were loaded before or at its call.

Importing this module runs the warm-up (about a second); nothing but the fork server imports it.
A warm-up that fails leaves the workers to load what they need themselves, as before; the
reason is kept in :data:`WARM_ERROR`. Kernels compiled here (a cold cache) are counted in
:data:`COMPILED_S`, which every worker inherits and reports with its rows
(:func:`pihyst.fleet._executors.compiled_in_task`), so the command line can say that the cache was cold.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any

from .._lazy import import_module
from ._executors import ENV, compile_seconds

__all__ = ["COMPILED_S", "MODULES", "WARM", "WARM_ERROR", "warm"]

#: The modules imported before the warm-up (the lazy packages' heavy parts), by task: a batch's
#: workers never run an experiment, a sweep's never read a batch's records.
_SHARED = ("numpy", "scipy.optimize", "pandas", "pihyst.identification._fit", "pihyst.files.modelfile")
MODULES = {
    "fit": (*_SHARED, "pihyst.files._tables", "pihyst.fleet._batch"),
    "sweep": (*_SHARED, "pihyst.experiments._runner", "pihyst.fleet._sweep"),
}

#: Seconds of the synthetic warm-up record (20 periods of its 10 Hz input: enough for the automatic
#: creep stage to try and keep a creep operator) and its sample period when the batch gives none.
_SECONDS, _DT = 2.0, 1e-3


def _synthetic_record(dt: float) -> bytes:
    """A short record of the modified PI model with a loop delay and creep, as CSV ``x,z``."""
    import numpy as np

    from ..model import Creep, ModifiedPI

    t = np.arange(round(_SECONDS / dt)) * dt
    x = 6.0 - 6.0 * np.cos(2 * np.pi * 10.0 * t) * np.exp(-0.3 * t)
    truth = ModifiedPI(r=np.linspace(0.0, 5.0, 5), w=np.array([0.6, 0.12, 0.1, 0.08, 0.05]),
                       d=np.array([0.0, 4.0]), ws=np.array([1.0, -0.05]), delay=3 * dt,
                       creep=Creep(tau=np.array([1.5]), w=np.array([0.1])))
    # Read-only, as a record's arrays are: the model then runs the kernel specialisation (numba
    # compiles one per array flags) that every fit runs, not one that only this record would load.
    x.setflags(write=False)
    table = np.column_stack([x, truth(x)])
    return ("x,z\n" + "".join(f"{a:.17g},{b:.17g}\n" for a, b in table)).encode()


def _warm_fit(body: dict | None) -> None:
    """:func:`fit_one` on the synthetic record with the batch's fit options (its columns are the
    record's own; reading a table is the same code whatever its columns)."""
    from ._batch import FitOptions, fit_one

    fit_options = {} if body is None else dict(body.get("fit") or {})
    columns = {} if body is None else dict(body.get("columns") or {})
    dt = columns.get("dt")
    # The batch's sample period where the record stays short and its 10 Hz input well sampled
    # (the kernels are the same for every period).
    dt = dt if isinstance(dt, (int, float)) and 2e-4 <= dt <= 5e-3 else _DT
    for o in (fit_options, {}):  # the batch's options; the defaults if they do not fit this record
        row = fit_one("warm-up", _synthetic_record(dt), FitOptions({"input_col": "x", "output_col": "z",
                                                                    "dt": dt}, o))
        if row.get("status") == "ok":
            return
    raise RuntimeError(f"the warm-up fit failed: {row.get('error')}")


def _warm_creep_layouts() -> None:
    """The creep low-pass kernel on a contiguous and on a strided column: the fit's creep stage
    passes one or the other by how many time constants it tries (pihyst/model/_creep.py), which
    depends on the record, so one synthetic fit reaches only one of them."""
    import numpy as np

    from ..model._creep import lowpass_bank

    x = np.linspace(0.0, 1.0, 8)
    for tau in ([0.05], [0.05, 0.5]):
        lowpass_bank(x, np.array(tau), _DT)


def _sweep_file_point(body: dict) -> dict | None:
    """The first point's document of the sweep file ``body["path"]`` with ``body["overrides"]``
    set on it (as ``pihyst experiment SPEC --sweep`` reads it)."""
    from ..files._safe_read import read_json
    from ._sweep import SweepSpec, first_point_doc

    doc = read_json(body["path"], what="sweep specification", max_bytes=10 * 2**20)
    doc.update(body.get("overrides") or {})
    return first_point_doc(SweepSpec.from_dict(doc))


def _warm_sweep(doc: dict | None) -> None:
    """:func:`run_point` on the sweep's first point, shortened to one short run per controller
    (the same controllers, so the same kernels); without a point, a short run of the chapter's
    Table 1 experiment."""
    from ._sweep import run_point

    if doc is None:
        from ..experiments import Sine, get_experiment

        doc = get_experiment("table1").replace(signals=(Sine(10.0),), protocols=("steady",),
                                               duration_s=0.5).to_dict()
    doc = dict(doc)
    if isinstance(doc.get("duration_s"), (int, float)):
        doc["duration_s"] = min(float(doc["duration_s"]), 0.5)
    if isinstance(doc.get("repeats"), int):
        doc["repeats"] = 1
    rows = run_point(0, doc, {})
    errors = [r["error"] for r in rows if r.get("error")]
    if errors:
        raise RuntimeError(f"the warm-up run failed: {errors[0]}")


def warm(spec: str | None = None) -> str | None:
    """Import the task's :data:`MODULES` and run the warm-up task ``spec``
    (:func:`pihyst.fleet._executors.warm_spec`; default: the fit's defaults); ``None`` when it all
    worked, else the one-line reason it did not."""
    try:
        doc: dict[str, Any] = json.loads(spec) if spec else {"task": "fit", "options": None}
        sweep = doc.get("task") in ("sweep", "sweep-file")
        for name in MODULES["sweep" if sweep else "fit"]:
            import_module(name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if sweep:
                body: Any = doc.get("options")
                _warm_sweep(_sweep_file_point(body) if doc["task"] == "sweep-file" else body)
            else:
                _warm_fit(doc.get("options"))
            _warm_creep_layouts()
        return None
    except Exception as e:  # a failed warm-up only means that the workers warm up themselves
        return f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"


#: Why the warm-up of this process failed (``None``: it worked). It ran at import.
WARM_ERROR = warm(os.environ.get(ENV))
#: Whether the warm-up of this process worked.
WARM = WARM_ERROR is None
#: Seconds the warm-up spent compiling kernels (0 with a warm cache).
COMPILED_S = compile_seconds()
