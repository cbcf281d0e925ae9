"""The parameter table of a model (one row per operator), as CSV for controllers and notebooks."""

from __future__ import annotations

import numpy as np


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


def parameters_csv(model) -> str:
    """:func:`parameters_table` as CSV text, with the kind, dt, units and offsets as comments."""
    kind = model.kind
    extra = ""
    if np.ndim(getattr(model, "c", None)) == 0 and hasattr(model, "x_max"):
        extra = f"; c={model.c!r}; loop x_min={model.x_min!r} x_max={model.x_max!r}"
    model = getattr(model, "model", model)
    head = (
        f"# pihyst {kind}; dt={model.dt!r}; units input={model.input_unit} "
        f"output={model.output_unit}; x_offset={model.x_offset!r}; z_offset={model.z_offset!r}{extra}\n"
    )
    return head + parameters_table(model).to_csv(index=False)
