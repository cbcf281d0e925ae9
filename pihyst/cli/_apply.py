"""``pihyst apply MODEL DATA``: run a model on a record, score it, re-zero it (``--tare``)."""

from __future__ import annotations

import json

import numpy as np

from ..errors import PihystError
from ..files._outputs import check_output, write_output
from ..identification._alignment import align
from ..identification._validation import Rezeroed, rezero_on_window, scored_from


def cmd_apply(args, _record, _inputs) -> int:
    """``pihyst apply``: ``_record`` and ``_inputs`` are the command line's own record reader and
    input list (passed in, so this module does not import the parser's)."""
    import pandas as pd

    from ..files.export.text import csv_text
    from ..files.modelfile import load

    if args.output:
        check_output(args.output, inputs=_inputs(args), force=args.force)
    model = load(args.model)
    rec = _record(args, need_output=False)
    own_delay = float(getattr(model, "delay", 0.0) or 0.0)
    if args.lag is not None and own_delay:
        # The lag replaces the model's own delay (scoring against a shifted record).
        model = model.replace(delay=0.0)
    lag = args.lag or 0
    raw_model, tared = model, None
    if args.tare is not None:
        if rec.z is None:
            raise PihystError("--tare needs the measured output: give --output-col")
        if not 0 <= lag < rec.x.size // 2:
            raise PihystError(f"--lag must be between 0 and half the record; got {lag}")
        tared = _apply_tare(model, rec, lag, args.tare)
        model = tared.model
    out = model(rec.x)
    columns = [(rec.input_name, rec.x), ("model_output", out)]
    scores: dict = {"samples": int(rec.x.size), "kind": model.kind,
                    "output_unit": getattr(model, "output_unit", None)}
    if args.lag is None and own_delay:
        scores["delay"] = own_delay
    if rec.z is not None:
        if not 0 <= lag < rec.x.size // 2:
            raise PihystError(f"--lag must be between 0 and half the record; got {lag}")
        measured = np.concatenate([align(rec.x, rec.z, lag)[1], np.full(lag, np.nan)])
        err = out - measured
        columns += [(rec.output_name, measured), ("error", err)]
        # With the model's own delay, the first output samples run on the held first input.
        start = scored_from(round(args.skip / rec.dt), own_delay if args.lag is None else 0.0, rec.dt)
        if tared is not None:
            start = max(start, tared.scored_from)
        scored = slice(start, rec.x.size - lag)
        if scored.stop - scored.start < 1:
            raise PihystError("--skip leaves no samples to score" if tared is None else
                              "--tare T0:T1 (with --skip) leaves no samples to score after T1")
        scores["scored_samples"] = scored.stop - scored.start
        scores.update(_error_scores(err[scored], measured[scored]))
        if tared is not None:
            scores["tare"] = {**tared.tare.to_dict(), "window_s": list(args.tare),
                              "fitted_samples": tared.fitted}
            scores["without_tare"] = _error_scores(raw_model(rec.x)[scored] - measured[scored],
                                                   measured[scored])
    if args.output:
        # Header cells come from the data file: written as text, never as a spreadsheet formula,
        # and kept apart from pihyst's own column names (a data column named "error" must
        # neither replace the error column nor take its name).
        names: list[str] = []
        for i, (name, _) in enumerate(columns):
            cell = name if i % 2 else csv_text(name)  # odd positions are pihyst's own names
            base, n = cell, 2
            while cell in names or (i % 2 == 0 and cell in ("model_output", "error")):
                cell, n = f"{base}_{n}", n + 1
            names.append(cell)
        table = pd.DataFrame({name: values for name, (_, values) in zip(names, columns, strict=True)})
        write_output(args.output, table.to_csv(index=False), inputs=_inputs(args), force=args.force)
        scores["output_file"] = str(args.output)
    if args.json:
        print(json.dumps(scores, indent=2))
    else:
        u_in, u = _shown(getattr(model, "input_unit", "")), _shown(getattr(model, "output_unit", ""))
        source = f"--dataset {args.dataset}" if args.dataset is not None else str(args.data)
        what = f"input column {_shown(rec.input_name)!r} ({u_in})"
        if rec.z is not None:
            what += f" against output column {_shown(rec.output_name)!r} ({u})"
        print(f"{model.kind} on {rec.x.size} samples of {_shown(source)}, {what}"
              + (f", with the model's delay {own_delay * 1e3:.4g} ms" if "delay" in scores else ""))
        if "tare" in scores:
            t = scores["tare"]
            print(f"tare on [{args.tare[0]:g}, {args.tare[1]:g}) s ({t['fitted_samples']} samples): "
                  f"gain {t['gain']:.6g}, offset {t['offset']:.6g} {u}; scored from {args.tare[1]:g} s on")
            w = scores["without_tare"]
            print(f"without tare: rmse {w['rmse']:.4g} {u} ({w['rmse_pct']:.3f} % of range), "
                  f"max {w['max_error']:.4g} {u} ({w['max_error_pct']:.3f} %)")
        if rec.z is not None:
            print(("with tare:    " if "tare" in scores else "")
                  + f"rmse {scores['rmse']:.4g} {u} ({scores['rmse_pct']:.3f} % of range), "
                  f"max {scores['max_error']:.4g} {u} ({scores['max_error_pct']:.3f} %) "
                  f"on {scores['scored_samples']} samples")
        if args.output:
            print(f"wrote {args.output}")
    return 0


def _shown(s: object) -> str:
    """A file name, column header or unit as one printable line for the terminal."""
    return "".join(c if c.isprintable() else "?" for c in str(s))[:200]


def _error_scores(err: np.ndarray, measured: np.ndarray) -> dict:
    """rmse and max error, in output units and % of the measured range (1 when flat)."""
    span = float(np.ptp(measured)) or 1.0
    rmse, worst = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
    return {"rmse": rmse, "rmse_pct": 100 * rmse / span, "max_error": worst,
            "max_error_pct": 100 * worst / span}


def _apply_tare(model, rec, lag: int, window: tuple[float, float]) -> Rezeroed:
    """The model re-zeroed on ``window`` (s) of the record, the measured column shifted by
    ``lag`` (:func:`pihyst.identification.rezero_on_window`, which ``fit --validate`` uses too)."""
    n = rec.x.size - lag
    try:
        return rezero_on_window(model, rec.x[:n], align(rec.x, rec.z, lag)[1][:n], rec.dt, window)
    except PihystError as e:
        raise PihystError(f"--tare {window[0]:g}:{window[1]:g}: {e}") from None
