"""``pihyst fit --batch``: fit many records with the same options (:func:`pihyst.fleet.fit_batch`).

::

    pihyst fit --batch 'records/*.csv' --input-col 1 --output-col 2 --dt 0.001 -o fits/
    pihyst fit --batch a.csv b.csv --validate c.csv ... -o fits/ --jobs 2

Patterns are expanded by pihyst too (``**`` included), so a quoted glob works on any shell.
``-o`` is a folder: new, empty, or an earlier batch's, which is resumed (records already fitted
with the same options and the same bytes are skipped). The exit status is 0 when every record
was fitted, 1 when some could not be (each is named, with its reason, in ``summary.csv``, and
listed on standard error).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
from contextlib import nullcontext

from ..errors import PihystError

__all__ = ["add_batch_arguments", "cmd_fit_batch", "expand", "fork_server_warmup", "worker_notices"]

_GLOB = set("*?[")


def _jobs(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1; got {s!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1; got {s!r}")
    return v


def add_batch_arguments(p: argparse.ArgumentParser) -> None:
    """The batch options of ``pihyst fit``."""
    p.add_argument("--batch", nargs="+", metavar="FILE_OR_GLOB",
                   help="fit every record named (files or glob patterns) with these options; -o is "
                        "then a folder for one model file per record and summary.csv/.json "
                        "(resumable: records already fitted with the same options are skipped)")
    p.add_argument("--jobs", type=_jobs, help="with --batch: worker processes (default: the machine's cores)")


def expand(patterns: list[str], *, option: str = "--batch") -> list[str]:
    """Files named by ``patterns``: existing paths as given, glob patterns expanded (sorted)."""
    out: list[str] = []
    for pat in patterns:
        if os.path.lexists(pat) or not _GLOB & set(pat):
            if os.path.isdir(pat):
                raise PihystError(f"`{option}` names files; {pat!r} is a folder: give {pat}/*.csv")
            out.append(pat)
            continue
        found = sorted(p for p in glob.glob(pat, recursive=True) if not os.path.isdir(p))
        if not found:
            raise PihystError(f"`{option}`: no file matches {pat!r}")
        out.extend(found)
    seen: set[str] = set()
    unique = []
    for p in out:  # a file named twice (a path and a pattern that matches it) is fitted once
        key = os.path.abspath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def _option_dicts(args) -> tuple[dict, dict]:
    """The batch's column and fit options from the command line (:class:`~pihyst.fleet.FitOptions`'
    two mappings), without importing NumPy."""
    columns = {"input_col": args.input_col, "output_col": args.output_col, "time_col": args.time_col,
               "dt": args.dt}
    fit = {
        "n_play": args.n_play, "n_deadzone": args.n_deadzone, "mode": args.mode, "spacing": args.spacing,
        "delay": args.delay, "lag": args.lag, "max_lag": args.max_lag, "max_delay": args.max_delay,
        "creep": None if args.no_creep else (args.creep_tau or "auto"), "period": args.period,
        "skip": args.skip, "train_fraction": args.train_fraction, "train_seconds": args.train_seconds,
        "refine": not args.no_refine, "input_unit": args.input_unit or "um",
        "output_unit": args.output_unit or "um",
    }
    if args.tare is not None:  # only then, so the options (and resumes) of batches without it stay
        fit["validation_tare"] = list(args.tare)
    return columns, fit


def _options(args):
    from ..fleet import FitOptions

    return FitOptions(*_option_dicts(args))


def fork_server_warmup(args) -> str | None:
    """What the pool's fork server warms up on for this command (pihyst/fleet/_preload.py): the
    batch's own fit options, or the sweep's first point; None (the defaults) for options that
    the command itself will refuse with its own message."""
    from ..fleet._executors import warm_spec

    try:
        if getattr(args, "batch", None):
            return warm_spec("fit", _option_dicts(args))  # no NumPy yet: the server starts first
        overrides = {k: getattr(args, k) for k in ("seed", "repeats") if getattr(args, k, None) is not None}
        return warm_spec("sweep-file", {"path": args.name, "overrides": overrides}) if args.name else None
    except (PihystError, TypeError, ValueError):
        return None


def worker_notices(res) -> None:
    """The lines of a batch or sweep (``res``) about its workers' kernels, on stderr: a cold
    cache (they compile in the workers; the command's own cold-cache line counts only its own
    process) and a failed warm-up of the fork server."""
    if res.compiled_s > 0:
        print(f"pihyst: compiling kernels (first run, {res.compiled_s:.1f} s in the workers): numba's "
              "cache was cold and is warm now; `pihyst warm` does this once after install", file=sys.stderr)
    if res.warm_error:
        shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in res.warm_error)
        print(f"pihyst: the workers' warm-up failed ({shown}); each worker loaded its kernels "
              "itself (slower, same results); please report it", file=sys.stderr)


def cmd_fit_batch(args) -> int:
    """Handler of ``pihyst fit --batch`` (returns the exit status)."""
    from ..fleet import fit_batch
    from ..progress import tqdm_bar

    if args.dataset is not None or args.data:
        raise PihystError("with --batch, name the records after --batch (not as DATA or --dataset)")
    if not args.output:
        raise PihystError("--batch needs -o FOLDER for the model files and the summary")
    if args.input_col is None or args.output_col is None:
        raise PihystError("--batch needs --input-col and --output-col")
    if args.dt is None and args.time_col is None:
        raise PihystError("the sample period is unknown: give --dt SECONDS or --time-col COLUMN")
    records = expand(args.batch)
    validation = expand(args.validate, option="--validate") if args.validate else []
    bar = nullcontext(None) if args.no_progress else tqdm_bar("batch fit", delay=0.0)
    with bar as progress:
        res = fit_batch(records, args.output, options=_options(args), validation=validation,
                        jobs=args.jobs, force=args.force, progress=progress)
    worker_notices(res)
    failed = [r for r in res.rows if r.get("status") != "ok"]
    if args.json:
        print(json.dumps({"out_dir": str(res.out_dir), "records": len(res.rows), "fitted": res.fitted,
                          "skipped": res.skipped, "failed": [{"record": r["path"], "error": r.get("error")}
                                                             for r in failed]}, indent=2))
    else:
        print(f"{len(res.rows)} records: {res.fitted} fitted now, {res.skipped} already done, "
              f"{len(failed)} failed")
        print(f"wrote {res.out_dir / 'summary.csv'} and summary.json")
    for r in failed:
        shown = repr(r["path"]).encode("ascii", "backslashreplace").decode("ascii")
        print(f"pihyst: record {shown} failed: {r.get('error')}", file=sys.stderr)
    return 1 if failed else 0
