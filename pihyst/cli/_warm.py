"""``pihyst warm``: compile every kernel once, into numba's on-disk cache, after install.

::

    pihyst warm [--json]

numba compiles a kernel at its first call with new argument types and keeps the machine code
on disk (pihyst/_jit.py says where); a fresh install therefore has a cold cache, and the first
fit, model run or experiment waits seconds for compilation. ``pihyst warm`` runs the library's
own calls once on small inputs (every model kind forward and inverse, with and without loop
delay and creep, step by step, a fit, the ill-conditioned inverses, a short experiment on the
simulated actuator), so every later process loads the kernels from the cache. Run it once
after installing or upgrading pihyst or numba; it is safe to run again (it then only loads).
A kernel called with other argument types than the library's (float64 arrays) still compiles
at its first such call, and the command line says so on stderr.
"""

from __future__ import annotations

import argparse
import json
import time

__all__ = ["add_warm_parser", "cmd_warm", "cold_cache_notice", "compile_record", "warm_kernels"]


def _models() -> None:
    import numpy as np

    from ..model import Creep, ModifiedPI
    from ..rate import RateDependentPI

    t = np.arange(400) * 1e-3
    x = 3.0 - 3.0 * np.cos(2 * np.pi * 5.0 * t)
    play = {"r": [0.0, 1.0, 2.0], "w": [0.6, 0.2, 0.1]}
    dead = {"d": [0.0, 2.0], "ws": [1.0, -0.1]}
    for extra in ({}, {"delay": 0.0025, "creep": Creep(tau=[0.05, 0.5], w=[0.01, 0.02])}):
        for model in (ModifiedPI(**play, **dead, **extra),
                      RateDependentPI(**play, **dead, c=[2e-4, 1e-4, 0.0], v_max=800.0, **extra)):
            z, inverse = model(x), model.inverse()
            inverse(z) if isinstance(model, ModifiedPI) else inverse(z, rate=model.input_rate(x))
            forward, backward = model.stepper(), inverse.stepper()
            for k in range(5):
                forward.step(float(x[k]))
                backward.step(float(z[k]))


def _fit() -> None:
    import numpy as np

    from ..identification import fit
    from ..model import ModifiedPI

    t = np.arange(4000) * 1e-3
    x = 6.0 - 6.0 * np.cos(2 * np.pi * 2.0 * t) * np.exp(-0.2 * t)
    truth = ModifiedPI(r=np.linspace(0.0, 5.0, 5), w=[0.6, 0.12, 0.1, 0.08, 0.05], d=[0.0, 4.0],
                       ws=[1.0, -0.05])
    fit(x, truth(x), dt=1e-3, n_play=5, n_deadzone=2, skip=0.0)


def _ill_conditioned() -> None:
    from ..ill_conditioned import ExactInverse, all_figures, chapter_example, loop_excitation

    model, x = chapter_example(), loop_excitation(10.0)
    all_figures(model, x)
    ExactInverse(model, x_min=0.0, x_max=10.0)(model(x))


def _experiment() -> None:
    from ..experiments import Sine, get_experiment, run_experiment

    spec = get_experiment("table1").replace(signals=(Sine(10.0),), protocols=("steady",), duration_s=0.5)
    run_experiment(spec)


#: The workloads of :func:`warm_kernels`, in order: (name, function).
WORKLOADS = (("models", _models), ("fit", _fit), ("ill-conditioned", _ill_conditioned),
             ("experiment", _experiment))


def warm_kernels() -> dict:
    """Run every workload of :data:`WORKLOADS` once, compiling what numba's cache lacks.

    Returns
    -------
    dict
        ``compiled`` (kernels compiled now, 0 when the cache was warm), ``compile_s`` (the
        seconds they took), ``total_s`` (the wall time of the whole warm-up) and ``workloads``
        (the seconds of each).
    """
    from .._jit import compiled

    before, t0, each = compiled(), time.perf_counter(), {}
    for name, work in WORKLOADS:
        t = time.perf_counter()
        work()
        each[name] = time.perf_counter() - t
    after = compiled()
    return {"compiled": after.count - before.count, "compile_s": after.seconds - before.seconds,
            "total_s": time.perf_counter() - t0, "workloads": each}


def compile_record():
    """What :func:`pihyst._jit.compiled` says now, or None before any kernel module is imported."""
    import sys

    return sys.modules["pihyst._jit"].compiled() if "pihyst._jit" in sys.modules else None


def cold_cache_notice(before) -> str | None:
    """The line that reports a cold cache: kernels compiled since ``before`` (a ``compiled()``).

    Parameters
    ----------
    before : pihyst._jit.Compiled or None
        The record when the command started; None when pihyst's kernels were not imported yet.

    Returns
    -------
    str or None
        ``"compiling kernels (first run, N s) ..."`` when something was compiled, else None.
    """
    now = compile_record()
    count, seconds = (before.count, before.seconds) if before else (0, 0.0)
    if now is None or now.count == count:  # None: no kernel module was imported
        return None
    return (f"compiling kernels (first run, {now.seconds - seconds:.1f} s): numba's cache was cold and "
            "is warm now; `pihyst warm` does this once after install")


def add_warm_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``warm`` command to the ``pihyst`` sub-command parsers."""
    p = subparsers.add_parser("warm", help="compile every kernel once into numba's cache (after install)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(func=cmd_warm, reports_compilation=True)
    return p


def cmd_warm(args) -> int:
    """``pihyst warm``: compile or load every kernel, and say which it was."""
    res = warm_kernels()
    if args.json:
        print(json.dumps(res, indent=2))
    elif res["compiled"]:
        print(f"compiled {res['compiled']} kernels in {res['compile_s']:.1f} s into numba's cache "
              f"(warm-up {res['total_s']:.1f} s); later runs load them from there")
    else:
        print(f"numba's cache was warm: every kernel loaded from it (warm-up {res['total_s']:.1f} s)")
    return 0
