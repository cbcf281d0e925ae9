"""``pihyst experiment``: run one of the chapter's experiments on the simulated actuator.

::

    pihyst experiment --list
    pihyst experiment NAME [--seed S] [--repeats K] [--json] [-o DIR]

The run happens on a background thread (:mod:`pihyst.experiments`) while the terminal shows a
progress bar on standard error; Ctrl-C cancels it within a fraction of a second and saves
nothing. The table goes to standard output (for ``table1`` beside the chapter's Table 1), or
as JSON with ``--json``; ``-o DIR`` saves CSV, JSON, the specification and, when Plotly is
installed (``pihyst[workbench]``; without it a line on standard error says how to install it),
the figure (``figure.json``) in ``DIR`` when it does not exist yet, else in a new subfolder
``DIR/NAME-YYYYmmdd-HHMMSS`` (nothing in ``DIR`` is replaced; a file at ``DIR`` is refused
before the run starts). The loop delay the delay-aware identifications estimated is printed
with its uncertainty (and is in ``info.delays`` of the JSON and of the saved ``info.json``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING

from ..errors import PihystError
from ..files._outputs import check_result_folder

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["add_experiment_parser", "cmd_experiment", "delay_lines"]


def _nonneg_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {s!r}")
    return v


MAX_REPEATS = 1000  # as the workbench's Repeats field: more is hours of simulation, not more insight


def _repeats(s: str) -> int:
    v = _nonneg_int(s)
    if not 1 <= v <= MAX_REPEATS:
        raise argparse.ArgumentTypeError(f"expected an integer between 1 and {MAX_REPEATS}; got {s!r}")
    return v


def add_experiment_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``experiment`` command to the ``pihyst`` sub-command parsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned; the handler is set as ``func``
        (``args.func(args) -> int``).
    """
    p = subparsers.add_parser(
        "experiment",
        help="run one of the chapter's experiments on the simulated actuator",
        description="Run a named experiment (see --list) on the simulated piezo actuator.",
    )
    p.add_argument("name", nargs="?", help="experiment name, e.g. table1 (see --list)")
    p.add_argument("--list", action="store_true", help="list the experiments and exit")
    p.add_argument("--seed", type=_nonneg_int, help="root seed (default: the experiment's)")
    p.add_argument("--repeats", type=_repeats, help=f"runs per condition (1 to {MAX_REPEATS})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="folder to save CSV, JSON, spec and (with Plotly) the figure in (created; "
                        "if it exists, a new subfolder NAME-YYYYmmdd-HHMMSS of it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--sweep", action="store_true",
                   help='NAME is then a JSON specification with a "sweep" section: run every point in '
                        "parallel into one table (see docs/fleets.md)")
    p.add_argument("--jobs", type=_repeats, help="with --sweep: worker processes (default: the cores)")
    p.set_defaults(func=cmd_experiment)
    return p


def _bar(fraction: float, elapsed: float, width: int = 30) -> str:
    filled = round(fraction * width)
    return f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %  {elapsed:6.1f} s"


def _show(table: pd.DataFrame) -> str:
    import pandas as pd  # at use: pandas costs 0.3 s to import, `pihyst --help` none

    with pd.option_context(
        "display.width",
        160,
        "display.max_columns",
        30,
        "display.max_rows",
        500,
        "display.float_format",
        "{:.4f}".format,
    ):
        return table.to_string(index=False)


def cmd_experiment(args) -> int:
    """Handler of ``pihyst experiment`` (returns the exit status)."""
    from ..experiments._background import start
    from ..experiments._chapter import get_experiment, list_experiments
    from ..experiments._figures import PLOTLY_HINT, plotly_available

    if args.list:
        for name, desc in list_experiments().items():
            print(f"{name:22s} {desc}")
        return 0
    if args.sweep:
        from ._sweep import cmd_sweep

        return cmd_sweep(args)
    if args.jobs is not None:
        raise PihystError("--jobs goes with --sweep")
    if not args.name:
        raise PihystError("name an experiment (e.g. `pihyst experiment table1`) or use --list")
    spec = get_experiment(args.name, seed=args.seed, repeats=args.repeats)
    if args.output is not None:
        check_result_folder(args.output)  # before the run, not after minutes of it
    show_bar = not args.no_progress and sys.stderr.isatty()
    started = time.perf_counter()
    handle = start(spec, out_dir=args.output)
    try:
        while not handle.wait(0.1):
            if show_bar:
                print(
                    _bar(handle.progress, time.perf_counter() - started), end="", file=sys.stderr, flush=True
                )
    except KeyboardInterrupt:
        handle.cancel()
        handle.wait(5.0)
        if show_bar:
            print(file=sys.stderr)
        raise
    if show_bar:
        print(_bar(1.0, time.perf_counter() - started), file=sys.stderr)
    result = handle.result()
    comparison = result.comparison()
    if args.json:
        doc = {
            "spec": spec.to_dict(),
            "table": json.loads(result.table.to_json(orient="records")),
            "info": result.info,
        }
        if handle.saved_to is not None:
            doc["saved_to"] = str(handle.saved_to)
        if comparison is not None:
            doc["chapter_comparison"] = json.loads(comparison.to_json(orient="records"))
        print(json.dumps(doc, indent=2, default=_json_default))
    else:
        print(f"{spec.name}: {spec.description}")
        print(_show(result.table))
        if comparison is not None:
            chapter = "Table 5" if spec.name == "table5" else "Table 1"
            print(f"\nsteady state beside the chapter's {chapter} (um):")
            print(_show(comparison))
        rate = result.info.get("rate_identification")
        if rate is not None:
            r2 = ", ".join(f"{v:.3f}" for v in rate["r_squared"])
            print(f"\nrate identification: R^2 per slope {r2}")
        for line in delay_lines(result.info):
            print(line)
        print(f"\nwall time {result.info['wall_time_s']:.1f} s")
        if handle.saved_to is not None:
            print(f"saved to {handle.saved_to}")
    if handle.saved_to is not None and not plotly_available():
        print(f"pihyst experiment: figure.json not written: {PLOTLY_HINT}", file=sys.stderr)
    return 0


_DELAY_LABELS = {
    "delay_identification": "delay-aware identification",
    "delay_rate_identification": "delay-aware rate identification",
}


def delay_lines(info: dict) -> list[str]:
    """Lines naming the loop delay each delay-aware identification estimated (or took), for
    ``result.info["delays"]``; empty when there is none."""
    delays = info.get("delays") or {}
    lines = ["\nloop delay (the delay-aware controllers):"] if delays else []
    for key, d in delays.items():
        u = d.get("delay_uncertainty_s")
        unc = f" +- {u * 1e3:.3f}" if u is not None else ""
        how = {
            "auto": "estimated from its record",
            "given": "given",
            "from delay_identification": "the identification's, records aligned by it",
        }.get(d["method"], d["method"])
        lines.append(f"  {_DELAY_LABELS.get(key, key)}: {d['delay_s'] * 1e3:.3f}{unc} ms ({how})")
    ident = info.get("delay_identification") or {}
    if delays and ident.get("creep_tau"):
        pairs = zip(ident["creep_tau"], ident["creep_w"], strict=True)
        ops = ", ".join(f"tau {t:.3g} s, weight {w:.3g}" for t, w in pairs)
        lines.append(f"  delay-aware identification creep: {ops} ({ident.get('creep_rule', 'given')})")
    return lines


def _json_default(v):
    import numpy as np  # loaded by the experiment that made v; not by `pihyst --help`

    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")
