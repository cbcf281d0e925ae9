"""The ``pihyst`` command line: fit, apply, invert, export, bench, experiment.

Errors print one line (``pihyst: error: ...``) and exit with status 1; usage errors exit 2;
an interrupt (Ctrl-C) exits 130 and a SIGTERM 143, both after removing their temporary files.

Output paths never destroy anything (:mod:`pihyst.files`): ``-o`` writes a new file, replaces
an existing regular file only with ``--force``, and refuses the input file itself and anything
that is not a regular file.
"""

from __future__ import annotations

import argparse
import errno
import signal
import sys
import warnings

from ..errors import PihystError
from ..files._outputs import check_output, write_output
from ._batch import add_batch_arguments
from ._bench import add_bench_parser
from ._excitation import add_excitation_parser
from ._experiment import add_experiment_parser
from ._report import write_and_report
from ._types import float_arg
from ._warm import add_warm_parser, cold_cache_notice, compile_record

# Sample periods the command line takes: 1 ns (1 GHz) to an hour. Outside that a number is a
# typing or unit mistake (a time column in ms read as seconds), and every delay, creep constant
# and rate computed from it would be off by the same factor.
DT_MIN, DT_MAX = 1e-9, 3600.0
# Creep constants and excitation periods beyond this many record durations cannot be told from a
# constant offset; the least squares become singular long before 1e300.
LONG_FACTOR = 1000.0
MAX_UNIT_CHARS = 40


def _positive_float(s: str) -> float:
    return float_arg(s, "a positive number", positive=True)


def _nonneg_float(s: str) -> float:
    return float_arg(s, "a number >= 0", nonneg=True)


def _dt(s: str) -> float:
    return float_arg(s, f"a sample period between {DT_MIN:g} and {DT_MAX:g} s", minimum=DT_MIN,
                      maximum=DT_MAX)


def _unit(s: str) -> str:
    """A unit label: printable text of at most 40 characters (it ends up in files and pages)."""
    shown = repr(s).encode("ascii", "backslashreplace").decode("ascii")
    if any(0xD800 <= ord(c) <= 0xDFFF for c in s):
        raise argparse.ArgumentTypeError(f"expected a unit in valid UTF-8 text; got {shown} "
                                         "(undecodable bytes)")
    if not s.strip() or not s.isprintable() or len(s) > MAX_UNIT_CHARS:
        raise argparse.ArgumentTypeError(
            f"expected a unit of 1 to {MAX_UNIT_CHARS} printable characters (e.g. um, V); got {shown:.80}")
    return s.strip()


def _tare_window(s: str) -> tuple[float, float]:
    """``T0:T1`` in seconds, 0 <= T0 < T1: the window ``pihyst apply --tare`` re-zeroes on."""
    t0, sep, t1 = s.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds (e.g. 1:5); got {s!r}")
    a = float_arg(t0, "T0:T1 with T0 a number of seconds >= 0", nonneg=True)
    b = float_arg(t1, "T0:T1 with T1 a number of seconds >= 0", nonneg=True)
    if not b > a:
        raise argparse.ArgumentTypeError(f"--tare T0:T1 must end after it starts; got {s!r}")
    return a, b


def _add_force(p: argparse.ArgumentParser, also: str = "") -> None:
    p.add_argument("--force", action="store_true",
                   help="replace the -o file if it exists (a regular file only; never the input)" + also)


def _lag(s: str) -> int | str:
    from ..identification._alignment import parse_lag

    try:
        return parse_lag(s, max_lag=None)
    except PihystError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _auto_or_seconds(s: str) -> float | str:
    if s.strip().lower() == "auto":
        return "auto"
    return float_arg(s, '"auto" or a number of seconds >= 0', nonneg=True)


def _n_play(s: str) -> int | str:
    if s.strip().lower() == "auto":
        return "auto"
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a whole number of operators or "auto"; got {s!r}') \
            from None


def _add_data_args(p: argparse.ArgumentParser, *, output_required: bool, many: bool = False) -> None:
    if many:
        p.add_argument("data", nargs="*", help="CSV or whitespace-separated tables (header row optional), "
                       "same columns; several are identified jointly as one model")
    else:
        p.add_argument("data", nargs="?", help="CSV or whitespace-separated table (header row optional)")
    p.add_argument("--dataset", metavar="NAME",
                   help="a shipped real record instead of a file (see `pihyst data list`); its "
                        "columns, sample period and units are known")
    p.add_argument("--input-col", help="input column: 1-based number or header name")
    p.add_argument(
        "--output-col", help="measured output column: 1-based number or header name"
        + (" (required)" if output_required else ""),
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--dt", type=_dt,
                   help="sample period in seconds (required unless --time-col or --dataset gives it)")
    g.add_argument("--time-col", help="time column (seconds); the sample period is its median step")


def _build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="pihyst",
        description="Prandtl-Ishlinskii hysteresis models of piezoelectric actuators.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("fit", help="identify a modified PI model from measured records (eq. 10)")
    _add_data_args(p, output_required=True, many=True)
    p.add_argument("-o", "--output", help="model file to write (JSON); without it the fit is only reported")
    p.add_argument("--n-play", type=_n_play, default=10,
                   help='play operators, n + 1 (default 10), or "auto": chosen on the --validate '
                        "records among 5, 10, 15, 20, 25 (never on the hold-out)")
    p.add_argument("--validate", action="append", metavar="FILE",
                   help="another record (same columns) the fitted model is scored on, as `pihyst "
                        "apply` scores it, beside the in-record hold-out (repeatable)")
    p.add_argument("--tare", type=_tare_window, metavar="T0:T1",
                   help="re-zero the model on [T0, T1) seconds of each --validate record (least-squares "
                        "gain and offset, as `pihyst apply --tare`) and score it from T1 on, beside "
                        "its raw score; --n-play auto then chooses on the re-zeroed scores")
    p.add_argument("--offsets", choices=("shared", "per-record"), default="shared",
                   help="with several records: one output offset for all (default), or one per record")
    p.add_argument("--n-deadzone", type=int, default=4,
                   help="dead-zone operators, m + 1 (default 4; 1 = classical PI)")
    p.add_argument("--mode", choices=("invertible", "unconstrained"), default="invertible")
    p.add_argument("--spacing", choices=("uniform", "importance"), default="uniform")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--delay", type=_auto_or_seconds, default="auto",
                   help='loop delay of the output behind the input in seconds (fractional), or '
                        '"auto" (default: estimated, with its uncertainty)')
    g.add_argument("--lag", type=_lag, help='the delay in whole samples, or "auto" (alias of --delay)')
    g = p.add_mutually_exclusive_group()
    g.add_argument("--max-delay", type=_nonneg_float, help="largest delay tried by auto, seconds "
                   "(default: 50 samples or 50 ms, whichever is longer, at most a quarter period)")
    g.add_argument("--max-lag", type=int, help="largest delay tried by auto, in samples")
    p.add_argument("--skip", type=_auto_or_seconds, default="auto",
                   help='seconds of start-up transient left out of the fit, or "auto" (default: '
                        "until the input has reached its minimum and its maximum once)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-creep", action="store_true", help="no creep operator")
    g.add_argument("--creep-tau", type=_positive_float, action="append", metavar="SECONDS",
                   help="time constant of a creep operator (repeatable; default: automatic)")
    p.add_argument("--period", type=_positive_float, metavar="SECONDS",
                   help="excitation period for the automatic delay range and creep rule (default: "
                        "the input's strongest spectral line; give it for a record of mixed kinds)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--train-seconds", type=_positive_float,
                   help="training window length after --skip; the rest is held out")
    g.add_argument("--train-fraction", type=float, default=1.0,
                   help="fraction of the record after --skip used for training (default 1)")
    p.add_argument("--no-refine", action="store_true", help="skip the nonlinear refinement")
    p.add_argument("--input-unit", type=_unit, help="unit of the input (default um, or the data set's)")
    p.add_argument("--output-unit", type=_unit, help="unit of the output (default um, or the data set's)")
    p.add_argument("--json", action="store_true", help="print the fit report as JSON")
    p.add_argument("--rate", action="store_true", help="the rate-dependent model (eq. 17-19) from records "
                   "at several rates, same columns: pihyst fit A B C --rate")
    p.add_argument("--output-lag", choices=("auto", "none"), default=None,
                   help="with --rate: also fit hysteresis + a first-order output lag, kept when "
                        "leave-one-rate-out says so (auto, the default), or not (none)")
    _add_force(p)
    add_batch_arguments(p)
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("apply", help="run a model (forward or inverse) on a column of a table")
    p.add_argument("model", help="model file")
    _add_data_args(p, output_required=False)
    p.add_argument("-o", "--output", help="CSV to write (input, model output[, measured, error])")
    p.add_argument("--lag", type=int,
                   help="samples by which the measured output lags the input, for a model without "
                        "its own delay (default: the model's delay, none if it has none)")
    p.add_argument("--skip", type=_nonneg_float, default=0.0,
                   help="seconds of start-up transient left out of the scores")
    p.add_argument("--tare", type=_tare_window, metavar="T0:T1",
                   help="re-zero the model's output (least-squares gain and offset) on [T0, T1) "
                        "seconds of the record, then score from T1 on, with and without it")
    p.add_argument("--json", action="store_true", help="print the scores as JSON")
    _add_force(p)
    p.set_defaults(func=_cmd_apply)

    p = sub.add_parser("invert", help="write the analytic inverse of a model (eq. 13)")
    p.add_argument("model", help="model file")
    p.add_argument("-o", "--output", required=True, help="inverse model file to write")
    p.add_argument("--force", action="store_true",
                   help="write eq. 13 parameters even for an ill-conditioned model (teaching), and "
                        "replace the -o file if it exists (a regular file only; never the input)")
    p.set_defaults(func=_cmd_invert)

    p = sub.add_parser("export", help="export a model for controllers (C header, CSV parameters)")
    p.add_argument("model", help="model file")
    p.add_argument("--format", choices=("c", "csv"), default="c")
    p.add_argument("--prefix", default="pihyst", help="C identifier prefix (default pihyst)")
    p.add_argument("-o", "--output", required=True, help="file to write")
    _add_force(p)
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("data", help="the real measured records that ship with pihyst")
    p.add_argument("action", choices=("list", "path"), help="list them, or print one's file path")
    p.add_argument("name", nargs="?", help="record name (for `path`)")
    p.set_defaults(func=_cmd_data)

    add_experiment_parser(sub)
    add_excitation_parser(sub)
    add_bench_parser(sub)
    add_warm_parser(sub)
    return ap


def _cmd_data(args) -> int:
    from ..files import _datasets as datasets

    if args.action == "path":
        if args.name is None:
            raise PihystError(f"name a record: {', '.join(datasets.names())}")
        print(datasets.path(args.name))
        return 0
    for name in datasets.names():
        d = datasets.info(name)
        cols = f"input column {d.input_col} ({d.input_unit}), output column {d.output_col} ({d.output_unit})"
        timing = f"time column {d.time_col}" if d.time_col else f"dt {d.dt:g} s"
        print(f"{name}\n    {d.title}\n    {cols}, {timing}\n    licence: {d.licence}")
    return 0


def _record(args, *, need_output: bool):
    """The record named on the command line (a file, or a shipped one with --dataset); main()
    has already refused a missing file or column as a usage error."""
    from ..files._tables import load_record

    source, input_col, output_col, time_col, dt = args.data, args.input_col, args.output_col, \
        args.time_col, args.dt
    shipped = None
    if args.dataset is not None:
        from ..files import _datasets as datasets

        if args.data is not None:
            raise PihystError("give a data file or --dataset, not both")
        shipped = datasets.info(args.dataset)
        source = datasets.path(args.dataset)
        input_col = input_col or shipped.input_col
        output_col = output_col or shipped.output_col
        if dt is None and time_col is None:
            time_col, dt = shipped.time_col, (None if shipped.time_col else shipped.dt)
    if dt is None and time_col is None:
        raise PihystError("the sample period is unknown: give --dt SECONDS or --time-col COLUMN "
                          "(a shipped record with --dataset knows its own)")
    for unit in ("input_unit", "output_unit"):
        if hasattr(args, unit) and getattr(args, unit) is None:
            setattr(args, unit, getattr(shipped, unit) if shipped else "um")
    rec = load_record(
        source, input_col=input_col, output_col=output_col if (need_output or output_col) else None,
        time_col=time_col, dt=dt,
    )
    if not DT_MIN <= rec.dt <= DT_MAX:
        raise PihystError(
            f"the sample period must be between {DT_MIN:g} and {DT_MAX:g} s; the time column "
            f"{time_col!r} gives {rec.dt:.6g} s: is it in seconds? (else give --dt SECONDS)"
        )
    _check_seconds(args, rec)
    return rec


def _check_seconds(args, rec) -> None:
    """Refuse durations on the command line that cannot fit the record (before any work)."""
    duration = rec.x.size * rec.dt
    within = {"skip": "--skip", "train_seconds": "--train-seconds", "delay": "--delay",
              "max_delay": "--max-delay"}
    for key, option in within.items():
        v = getattr(args, key, None)
        if isinstance(v, float) and v >= duration:
            raise PihystError(f"`{option}` must be shorter than the record ({rec.x.size} samples, "
                              f"{duration:.6g} s); got {v:g} s")
    longest = LONG_FACTOR * duration
    for key, option, shortest, why in (
        ("creep_tau", "--creep-tau", rec.dt, "one sample"),
        ("period", "--period", 2 * rec.dt, "two samples"),
    ):
        values = getattr(args, key, None)
        for v in values if isinstance(values, list) else [values]:
            if v is not None and not shortest <= v <= longest:
                raise PihystError(
                    f"`{option}` must be between {why} ({shortest:.6g} s) and {LONG_FACTOR:g} times "
                    f"the record ({longest:.6g} s); got {v:g} s"
                )


def _input_file(args) -> str | None:
    """The data file a command reads (a shipped record's path with --dataset)."""
    if getattr(args, "dataset", None) is not None and getattr(args, "data", None) is None:
        from ..files import _datasets as datasets

        return str(datasets.path(args.dataset))
    return getattr(args, "data", None)


def _inputs(args) -> tuple:
    return tuple(p for p in (getattr(args, "model", None), _input_file(args)) if p is not None)


def _bar(args, description: str):
    from contextlib import nullcontext

    from ..progress import tqdm_bar

    return nullcontext(None) if args.no_progress else tqdm_bar(description)


def _fit_inputs(args) -> tuple:
    """Every file ``fit`` reads: its records (or the shipped one) and the validation records."""
    data = list(args.data) if args.data else ([_input_file(args)] if args.dataset is not None else [])
    return tuple(data) + tuple(args.validate or ())


def _one(args, path: str | None):
    """The record of one data file with the command line's columns (``None``: --dataset; a file
    beside --dataset, a validation record, takes the shipped record's columns)."""
    changes: dict[str, object] = {"data": path}
    if path is not None and args.dataset is not None:
        from ..files import _datasets as datasets

        d = datasets.info(args.dataset)
        changes.update(dataset=None, input_col=args.input_col or d.input_col,
                       output_col=args.output_col or d.output_col)
        if args.dt is None and args.time_col is None:
            changes.update(time_col=d.time_col, dt=None if d.time_col else d.dt)
    return _record(argparse.Namespace(**{**vars(args), **changes}), need_output=True)


def _fit_records(args) -> tuple[list, list]:
    """The records to fit (one per data file, or the shipped one) and the validation records."""
    import os

    from ..identification import Record

    paths = list(args.data) or [None]
    if args.dataset is not None and args.data:
        raise PihystError("give data files or --dataset, not both")
    if args.dataset is not None:
        from ..files import _datasets as datasets

        shipped = datasets.info(args.dataset)
    for unit in ("input_unit", "output_unit"):  # as _record sets them, once for all records
        if getattr(args, unit) is None:
            setattr(args, unit, getattr(shipped, unit) if args.dataset is not None else "um")
    loaded = [(p, _one(args, p)) for p in paths]
    dt = loaded[0][1].dt
    skip = "auto" if args.skip == "auto" else round(args.skip / dt)
    records = [Record.from_table(rec, name=args.dataset if p is None else os.path.basename(p), skip=skip)
               for p, rec in loaded]
    validation = [Record.from_table(_one(args, p), name=os.path.basename(p)) for p in args.validate or ()]
    return records, validation


def _cmd_fit(args) -> int:
    if args.tare is not None and (args.rate or not args.validate):
        mode = " (not with --rate)" if args.rate else ""
        raise PihystError(f"--tare re-zeroes the --validate records of a fit; give --validate FILE{mode}")
    if args.batch:  # before the fit's import: a batch's parent process never fits (nor imports numba)
        from ._batch import cmd_fit_batch

        return cmd_fit_batch(args)
    from ..identification._fit import fit

    if args.jobs:
        raise PihystError("--jobs goes with --batch (one fit runs in one process)")
    if args.rate:
        from ._fit_rate import cmd_fit_rate

        return cmd_fit_rate(args, _record, _bar)
    if args.output_lag is not None:
        raise PihystError("--output-lag goes with --rate (it is chosen by leave-one-rate-out validation)")
    inputs = _fit_inputs(args)
    if args.output:
        check_output(args.output, inputs=inputs, force=args.force)
    records, validation = _fit_records(args)
    dt = records[0].dt
    train_samples = None if args.train_seconds is None else round(args.train_seconds / dt)
    creep = None if args.no_creep else (args.creep_tau or "auto")
    with _bar(args, "fit") as progress:
        res = fit(
            records, n_play=args.n_play, n_deadzone=args.n_deadzone, mode=args.mode,
            spacing=args.spacing, delay=args.delay, lag=args.lag, max_lag=args.max_lag,
            max_delay=args.max_delay, creep=creep, period=args.period,
            train_fraction=args.train_fraction, train_samples=train_samples,
            refine=not args.no_refine, offsets=args.offsets, validate=validation,
            validation_tare=args.tare, input_unit=args.input_unit, output_unit=args.output_unit,
            progress=progress,
        )
    return write_and_report(args, res, inputs)


def _cmd_apply(args) -> int:
    from ._apply import cmd_apply

    return cmd_apply(args, _record, _inputs)


def _cmd_invert(args) -> int:
    from ..files.modelfile import dumps, load

    check_output(args.output, inputs=_inputs(args), force=args.force)
    model = load(args.model)
    if not hasattr(model, "inverse"):
        raise PihystError(
            f"a {model.kind} model is already a feedforward controller (desired output -> input); "
            "it has no separate inverse file. Use `pihyst export` for its C header"
        )
    inv = model.inverse(force=True) if args.force else model.inverse()
    write_output(args.output, dumps(inv), inputs=_inputs(args), force=args.force)
    if getattr(inv, "forced", False):
        print("warning: the model is ill-conditioned; wrote the eq. 13 parameters, which are NOT "
              "an inverse (chapter Fig. 17)", file=sys.stderr)
    print(f"wrote {args.output} ({inv.kind})")
    return 0


def _cmd_export(args) -> int:
    from ..files.export import export_c, parameters_csv
    from ..files.modelfile import load

    check_output(args.output, inputs=_inputs(args), force=args.force)
    model = load(args.model)
    text = export_c(model, args.prefix) if args.format == "c" else parameters_csv(model)
    write_output(args.output, text, inputs=_inputs(args), force=args.force)
    print(f"wrote {args.output}")
    return 0


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so every ``finally`` removes its temporary files."""


def _on_sigterm(signum, frame):
    raise Terminated()


#: ``main``'s kernel-compilation record before it is taken (a SIGTERM can come first).
_NOT_YET = object()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings for users: one line each, without numpy's floating-point noise.

    NumPy's RuntimeWarnings (overflow, invalid value, mean of an empty slice) are about
    intermediate numbers the library checks itself; they say nothing a user can act on. A
    warning pihyst issues on purpose (its own category) is printed as one line.
    """
    if issubclass(category, RuntimeWarning) and not category.__module__.startswith("pihyst"):
        return
    print(f"pihyst: warning: {message}", file=sys.stderr)


def _tolerant_streams() -> None:
    # A path from argv can hold undecodable bytes (surrogates); printing it must not crash.
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (ValueError, OSError):
                pass


def main(argv: list[str] | None = None) -> int:
    """Run one ``pihyst`` command and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``pihyst`` (default: ``sys.argv[1:]``), e.g.
        ``["fit", "--dataset", "ntu-p885", "-o", "m.json"]``.

    Returns
    -------
    int
        0 on success; 1 when pihyst refused the input (one line on standard error saying what to
        fix); bad options end in argparse's exit status 2.
    """
    parser = _build_parser()
    args = parser.parse_args(argv)
    batch = getattr(args, "batch", None)  # `fit --batch` checks its own records and columns
    # `experiment --sweep` runs a sweep; `excitation --sweep F0 F1` is a chirp's band, no pool
    if batch or (args.command == "experiment" and getattr(args, "sweep", False)):
        from ..fleet._executors import start_fork_server
        from ._batch import fork_server_warmup

        # its warm-up (the command's own fit options or sweep point) runs beside this process's imports
        start_fork_server(fork_server_warmup(args))
    if getattr(args, "dataset", None) is None and hasattr(args, "input_col") and not batch:
        if not args.data:  # None, or no file for fit's list
            parser.error(f"{args.command}: name a data file, or a shipped record with --dataset NAME")
        if args.input_col is None:
            parser.error(f"{args.command}: --input-col is required with a data file")
        if args.command == "fit" and args.output_col is None:
            parser.error("fit: --output-col is required with a data file")
    _tolerant_streams()
    previous, installed, compiled_before = signal.getsignal(signal.SIGTERM), False, _NOT_YET
    try:
        # Inside the try, and marked installed first: the handler can run as soon as it is set,
        # still inside this statement; that SIGTERM is caught below and the handler restored.
        try:
            installed = True
            signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread (an embedding program): leave its handler alone
            installed = False
        compiled_before = compile_record()
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except PihystError as e:
        print(f"pihyst: error: {e}", file=sys.stderr)
    except OSError as e:
        print(f"pihyst: error: {_os_error(e)}", file=sys.stderr)
    except MemoryError:
        print("pihyst: error: out of memory: use a shorter record or fewer operators or samples",
              file=sys.stderr)
    except Terminated:
        print("pihyst: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("pihyst: interrupted", file=sys.stderr)
        return 130
    except _linalg_errors() as e:
        print(f"pihyst: error: the least squares cannot be solved for these settings ({e}): use "
              "fewer operators or other time constants", file=sys.stderr)
    except Exception as e:  # a bug: still one line for the user, and what to report
        print(f"pihyst: internal error: {type(e).__name__}: {_one_line(e)}; please report it with "
              "the command line", file=sys.stderr)
        return 70
    finally:
        if installed and previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if (compiled_before is not _NOT_YET and not getattr(args, "reports_compilation", False)
                and (notice := cold_cache_notice(compiled_before))):
            print(f"pihyst: {notice}", file=sys.stderr)
    return 1


def _linalg_errors() -> tuple[type[BaseException], ...]:
    """NumPy's ``LinAlgError`` once NumPy is imported (before that no command can have raised it),
    so that the command line itself does not import NumPy."""
    numpy = sys.modules.get("numpy")
    return (numpy.linalg.LinAlgError,) if numpy is not None else ()


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())[:300]


def _os_error(e: OSError) -> str:
    where = f" {e.filename}" if getattr(e, "filename", None) else ""
    reason = e.strerror or _one_line(e)
    hint = {errno.ENOSPC: ": the disk is full, free space or write elsewhere",
            errno.EROFS: ": the file system is read-only, write elsewhere",
            errno.EACCES: ": no permission, write elsewhere",
            errno.EDQUOT: ": over the disk quota, free space or write elsewhere"}.get(e.errno or 0, "")
    return f"cannot access{where}: {reason}{hint}"


if __name__ == "__main__":
    sys.exit(main())
