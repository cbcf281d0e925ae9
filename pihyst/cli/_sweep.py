"""``pihyst experiment SPEC --sweep``: run a sweep (:func:`pihyst.fleet.run_sweep`).

``SPEC`` is a JSON experiment specification with a ``"sweep"`` section (see
:mod:`pihyst.fleet`); ``--jobs N`` worker processes (default: the machine's cores). The tidy
table (one row per run) is summarised on standard output (mean, standard deviation and worst
rmse per swept value and controller) or printed whole with ``--json``; ``-o DIR`` saves
``table.csv``, ``table.json``, ``sweep.json`` and ``figure.json`` (the spread) in a new folder,
with the journal ``sweep.jsonl`` that every point is appended to as it finishes: the same
command run again after a kill resumes the sweep in that folder (see docs/fleets.md).
"""

from __future__ import annotations

import json
import sys
from contextlib import nullcontext

import pandas as pd

from ..errors import PihystError
from ..files._outputs import check_result_folder

__all__ = ["cmd_sweep"]


def _summary(table: pd.DataFrame, by: list[str]) -> pd.DataFrame | None:
    if "rmse_um" not in table or table["rmse_um"].isna().all():
        return None
    keys = [c for c in by if c in table] + (["controller"] if "controller" in table else [])
    if not keys:
        keys = ["point"]
    g = table.dropna(subset=["rmse_um"]).groupby(keys, sort=False, dropna=False)["rmse_um"]
    out = g.agg(runs="size", rmse_mean="mean", rmse_std=lambda v: v.std(ddof=0), rmse_max="max")
    return out.reset_index()


def cmd_sweep(args) -> int:
    """Handler of ``pihyst experiment SPEC --sweep`` (returns the exit status)."""
    from ..files._safe_read import read_json
    from ..fleet import SweepSpec, run_sweep
    from ..progress import tqdm_bar

    if not args.name:
        raise PihystError("--sweep needs SPEC: a JSON experiment specification with a \"sweep\" section")
    doc = read_json(args.name, what=f"sweep specification {args.name}", max_bytes=10 * 2**20)
    if isinstance(doc, dict):
        for key in ("seed", "repeats"):
            if getattr(args, key) is not None:
                doc[key] = getattr(args, key)
    sweep = SweepSpec.from_dict(doc)
    if args.output is not None:
        check_result_folder(args.output)  # before the runs, not after them
    bar = nullcontext(None) if args.no_progress else tqdm_bar("sweep", delay=0.0)
    with bar as progress:
        result = run_sweep(sweep, out_dir=args.output, jobs=args.jobs, progress=progress)
    from ._batch import worker_notices

    worker_notices(result)
    saved = result.folder if args.output is not None else None
    errors = [(r.get("point"), r["error"]) for r in result.rows() if r.get("error")]
    if args.json:
        _print_json(sweep, result, saved)
    else:
        params = [c for c in sweep.parameter_columns if c != "root_seed"]
        summary = _summary(result.compact([*params, "point", "controller", "rmse_um"]), params)
        rows = sum(1 for _ in result.rows())
        print(f"{sweep.base.get('name', 'sweep')}: {sweep.size} points, {rows} rows")
        if result.skipped:
            print(f"{result.skipped} points were already in {result.journal} (resumed); {result.ran} ran now")
        if summary is not None:
            with pd.option_context("display.width", 160, "display.max_columns", 30,
                                   "display.max_rows", 500, "display.float_format", "{:.4f}".format):
                print(summary.to_string(index=False))
        if saved is not None:
            print(f"saved to {saved}")
    for point, error in errors:
        print(f"pihyst: sweep point {point} failed: {error}", file=sys.stderr)
    return 1 if errors else 0


def _print_json(sweep, result, saved) -> None:
    """The sweep and its table as one JSON document, written a row at a time."""
    import math

    head = json.dumps({"sweep": sweep.to_dict()}, indent=2)[:-2]  # without the closing brace
    out = sys.stdout
    out.write(head + ',\n  "table": [')
    sep = "\n    "
    for row in result.rows():
        clean = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
        out.write(sep + json.dumps(clean, allow_nan=False, default=str))
        sep = ",\n    "
    out.write("\n  ]")
    if saved is not None:
        out.write(f',\n  "saved_to": {json.dumps(str(saved))}')
    out.write("\n}\n")
