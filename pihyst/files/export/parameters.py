"""The parameter table of a model (one row per operator), as CSV for controllers and notebooks.

Text that comes from the model (its kind and unit labels) enters the file only through
:func:`pihyst.files.export.text.csv_text`: one line, never read as a formula. The comment lines above
the table hold the kind, ``dt``, units, offsets, the loop delay and (for a model with creep) the
creep operators and (for a tared model) its tare; the table's columns are those it always had.
"""

from __future__ import annotations

import numpy as np

from ...model._tare import TaredModel, untared
from .text import csv_text


def parameters_table(model):
    """The model's parameters as a pandas table (one row per operator), for CSV export.

    A rate-dependent inverse is listed by the forward parameters it is computed from.
    """
    import pandas as pd

    model = getattr(model, "model", model)
    rows = []
    for i, (r, w, y0, W) in enumerate(zip(model.r, model.w, model.y0, model.slopes, strict=True)):
        rows.append({"part": "play", "index": i, "threshold": r, "weight": w, "slope": W, "y0": y0})
    for j, (d, w, W) in enumerate(zip(model.d, model.ws, model.saturation_slopes, strict=True)):
        rows.append({"part": "saturation", "index": j, "threshold": d, "weight": w, "slope": W})
    extra = getattr(model, "c", None)
    table = pd.DataFrame(rows)
    if extra is not None and np.ndim(extra) == 1 and len(extra) == model.n_play:
        table["rate_coefficient"] = list(np.asarray(extra, dtype=float)) + [np.nan] * model.n_deadzone
    return table


def _comment_text(s: object) -> str:
    # A comment line is one cell to a spreadsheet only while it holds no separator or quote.
    return csv_text(s).replace(",", ";").replace('"', "'")


def parameters_csv(model) -> str:
    """:func:`parameters_table` as CSV text, with the kind, dt, units, offsets, delay and creep as comments.

    The first line is ``# pihyst <kind>; dt=...; units input=... output=...; x_offset=...;
    z_offset=...; delay=...`` (then, for a singularity-free controller, its ``c`` and loop); a
    model with creep adds ``# creep tau=[...]; w=[...]; c0=[...]`` (seconds, output units per input
    unit, input units) and a tared model ``# tare gain=...; offset=...`` (output units).
    """
    kind = model.kind
    extra = ""
    if np.ndim(getattr(model, "c", None)) == 0 and hasattr(model, "x_max"):
        extra = f"; c={model.c!r}; loop x_min={model.x_min!r} x_max={model.x_max!r}"
    delay = float(getattr(model, "delay", 0.0))
    tare = model.tare if isinstance(model, TaredModel) else None
    model = getattr(untared(model), "model", untared(model))
    head = (
        f"# pihyst {_comment_text(kind)}; dt={model.dt!r}; units input={_comment_text(model.input_unit)} "
        f"output={_comment_text(model.output_unit)}; x_offset={model.x_offset!r}; "
        f"z_offset={model.z_offset!r}; delay={delay!r}{extra}\n"
    )
    creep = getattr(model, "creep", None)
    if creep is not None:
        vals = "; ".join(
            f"{name}=[{' '.join(repr(float(v)) for v in arr)}]"
            for name, arr in (("tau", creep.tau), ("w", creep.w), ("c0", creep.c0))
        )
        head += f"# creep {vals}\n"
    if tare is not None:
        head += f"# tare gain={tare.gain!r}; offset={tare.offset!r}\n"
    return head + parameters_table(model).to_csv(index=False)
