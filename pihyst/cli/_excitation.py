"""``pihyst excitation``: write the designed identification record as CSV for a real rig.

::

    pihyst excitation -o FILE.csv --dt SECONDS --min V --max V [--rest V] [--duration SECONDS]
                      [--frequency HZ] [--sweep F0 F1] [--hold SECONDS] [--unit V] [--force]

The signal is :func:`pihyst.experiments.identification_excitation` (its segments are listed in
docs/identification-records.md): a settle-in, the major loop, amplitude ramps, holds, nested
minor loops entered from above and below, a rate sweep, and the end at rest. The file has two
columns, ``time_s`` and ``command_<unit>``, one row a sample; the segments and their time
windows are printed (``--json``: as JSON), so a fit can skip the settle-in.
"""

from __future__ import annotations

import argparse
import json

from ..errors import PihystError
from ..files._outputs import check_output, write_output
from ._types import float_arg

__all__ = ["add_excitation_parser", "cmd_excitation"]

#: Sample periods the command takes, s (as ``pihyst fit``'s --dt).
DT_MIN, DT_MAX = 1e-9, 3600.0
#: Longest unit label of the command column, characters (it ends up in the file's header).
MAX_UNIT_CHARS = 40


def _finite(s: str) -> float:
    return float_arg(s, "a finite number")


def _positive(s: str) -> float:
    return float_arg(s, "a positive number", positive=True)


def _unit(s: str) -> str:
    if not s.strip() or not s.isprintable() or len(s) > MAX_UNIT_CHARS:
        shown = repr(s).encode("ascii", "backslashreplace").decode("ascii")
        raise argparse.ArgumentTypeError(
            f"expected a unit of 1 to {MAX_UNIT_CHARS} printable characters (e.g. V); got {shown:.80}")
    return s.strip()


def add_excitation_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``excitation`` command to the ``pihyst`` sub-command parsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned; the handler is set as ``func``.
    """
    p = subparsers.add_parser(
        "excitation", help="write a designed identification record (time, command) as CSV",
        description="Write an identification signal for a real rig: settle-in, major loop, "
                    "amplitude ramps, holds, nested minor loops from above and below, a rate "
                    "sweep, back at rest (docs/identification-records.md).")
    p.add_argument("-o", "--output", required=True, help="CSV file to write")
    p.add_argument("--dt", type=_positive, required=True, help="sample period of the rig, seconds")
    p.add_argument("--min", type=_finite, required=True, dest="x_min", help="lowest command")
    p.add_argument("--max", type=_finite, required=True, dest="x_max", help="highest command")
    p.add_argument("--rest", type=_finite,
                   help="command at rest, where the record starts and ends (default --min)")
    p.add_argument("--duration", type=_positive, metavar="SECONDS",
                   help="total length; the holds and the rate sweep fill it (default: about 46 s "
                        "at 1 Hz)")
    p.add_argument("--frequency", type=_positive, default=1.0, metavar="HZ",
                   help="frequency of the major loop, the amplitude ramps and the minor loops "
                        "(default 1)")
    p.add_argument("--sweep", type=_positive, nargs=2, metavar=("F0", "F1"),
                   help="band of the log rate sweep, Hz (default 0.5 to 20, or to a twentieth of "
                        "the sample rate if lower)")
    p.add_argument("--hold", type=_positive, metavar="SECONDS",
                   help="length of each of the four holds (default 2; not with --duration)")
    p.add_argument("--unit", type=_unit, default="V", help="unit of the command (default V)")
    p.add_argument("--json", action="store_true", help="print the segments as JSON")
    p.add_argument("--force", action="store_true",
                   help="replace the -o file if it exists (a regular file only)")
    p.set_defaults(func=cmd_excitation)
    return p


def _check_args(args) -> None:
    """Refuse inconsistent options in the command line's own words, before any work."""
    if not DT_MIN <= args.dt <= DT_MAX:
        raise PihystError(f"--dt must be between {DT_MIN:g} and {DT_MAX:g} s; got {args.dt:g}")
    if not args.x_max > args.x_min:
        raise PihystError(f"--max must be above --min; got --min {args.x_min:g} --max {args.x_max:g}")
    if args.rest is not None and not args.x_min <= args.rest <= args.x_max:
        raise PihystError(f"--rest must lie between --min {args.x_min:g} and --max {args.x_max:g}; "
                          f"got {args.rest:g}")
    if args.sweep is not None and not args.sweep[1] > args.sweep[0]:
        raise PihystError(f"--sweep F0 F1 must rise (F1 > F0); got {args.sweep[0]:g} {args.sweep[1]:g}")


def cmd_excitation(args) -> int:
    """Handler of ``pihyst excitation``; returns the exit status."""
    from ..experiments._excitation import excitation_csv, excitation_design

    check_output(args.output, force=args.force)
    _check_args(args)
    design: dict = {"major_hz": args.frequency}
    if args.rest is not None:
        design["rest"] = args.rest
    if args.sweep is not None:
        design["sweep_hz"] = tuple(args.sweep)
    if args.hold is not None:
        if args.duration is not None:
            raise PihystError("give --duration or --hold, not both (the holds fill the duration)")
        design["hold_s"] = args.hold
    ex = excitation_design(args.dt, args.x_min, args.x_max, duration_s=args.duration, **design)
    t, x = ex.sample(args.dt)
    write_output(args.output, excitation_csv(t, x, unit=args.unit), force=args.force)
    segments = [{"name": s.name, "start_s": s.start_s, "stop_s": s.stop_s} for s in ex.segments]
    if args.json:
        print(json.dumps({"output_file": str(args.output), "samples": int(t.size), "dt": args.dt,
                          "duration_s": float(t[-1]), "min": ex.x_min, "max": ex.x_max,
                          "rest": ex.rest, "sweep_hz": list(ex.sweep_hz), "skip_s": ex.segments[0].stop_s,
                          "period_s": 1 / ex.major_hz, "segments": segments},
                         indent=2))
        return 0
    print(f"wrote {args.output}: {t.size} samples every {args.dt:g} s ({t[-1]:.6g} s), "
          f"{ex.x_min:g} to {ex.x_max:g} {args.unit}, rest {ex.rest:g}")
    for s in segments:
        print(f"  {s['start_s']:9.4f} - {s['stop_s']:9.4f} s  {s['name']}")
    print(f"fit with --skip {ex.segments[0].stop_s:g} --period {1 / ex.major_hz:g} (the settle-in; the "
          "major loop's period, for the automatic delay range and creep rule)")
    return 0
