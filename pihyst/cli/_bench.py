"""``pihyst bench``: the speed figures, each beside its reference measured in the same run.

::

    pihyst bench [--samples N] [--reference-samples N] [--json] [--no-fit] [--no-startup]

The kernels against plain numpy loops and against the model's exported C header, the default
NTU fit, and the start-up (``import pihyst``, ``pihyst --help``) against ``import numpy``; the
measurements are in :mod:`pihyst.cli._speed`.
"""

from __future__ import annotations

import argparse
import json

__all__ = ["add_bench_parser", "cmd_bench"]

MIN_BENCH_SAMPLES, MAX_BENCH_SAMPLES = 100, 20_000_000


def _bench_samples(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer; got {s!r}") from None
    if not MIN_BENCH_SAMPLES <= v <= MAX_BENCH_SAMPLES:
        raise argparse.ArgumentTypeError(
            f"expected an integer between {MIN_BENCH_SAMPLES} and {MAX_BENCH_SAMPLES}; got {s!r}")
    return v


def _bar(args, description: str):
    from contextlib import nullcontext

    from ..progress import tqdm_bar

    return nullcontext(None) if args.no_progress else tqdm_bar(description)


def add_bench_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``bench`` command to the ``pihyst`` sub-command parsers."""
    p = subparsers.add_parser("bench", help="benchmark the compiled kernels against plain numpy loops")
    p.add_argument("--samples", type=_bench_samples, default=1_000_000,
                   help="samples for the forward runs")
    p.add_argument("--reference-samples", type=_bench_samples, default=50_000,
                   help="samples for the plain-loop reference (timed per sample)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-fit", action="store_true", help="leave out the timing of the default NTU fit")
    p.add_argument("--no-startup", action="store_true",
                   help="leave out the start-up times (import pihyst, pihyst --help against import numpy)")
    p.add_argument("--no-simulator", action="store_true",
                   help="leave out the simulated actuator's real-time factor (against its reference loop)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_bench)
    return p


def cmd_bench(args) -> int:
    """``pihyst bench``: measure, then print the report (``--json``: as JSON)."""
    from ._speed import (
        bench_fit,
        format_fit_report,
        format_report,
        format_simulator_report,
        format_startup_report,
        load_average,
        run_benchmarks,
        simulator_speed,
        startup_times,
    )

    with _bar(args, "bench") as progress:
        if progress:
            progress(0.0, "kernels")
        load = load_average()
        res = run_benchmarks(samples=args.samples, reference_samples=args.reference_samples)
        res["load_average"] = load
        if not args.no_fit:
            if progress:
                progress(0.7, "default NTU fit")
            res["fit"] = bench_fit()
        if not args.no_simulator:
            if progress:
                progress(0.8, "simulated actuator")
            res["simulator"] = simulator_speed()
        if not args.no_startup:
            if progress:
                progress(0.9, "start-up")
            res["startup"] = startup_times()
            res["startup_load_average"] = load_average()
        if progress:
            progress(1.0, "done")
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_report(res))
        if "fit" in res:
            print(format_fit_report(res["fit"]))
        if "simulator" in res:
            print(format_simulator_report(res["simulator"]))
        if "startup" in res:
            print(format_startup_report(res["startup"], res["startup_load_average"]))
    return 0
