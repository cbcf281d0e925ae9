"""The *Rate* views: slopes against rate (chapter Fig. 11) and the rate records' tables.

:func:`rate_view` draws the session's rate fit, from the simulated actuator or from uploaded
records. :func:`rate_records_note` lists the uploaded records (name, rows, measured rate), and
:func:`rate_comparison_note` each record's error for every model the fit carries
(:class:`pihyst.rate.RateComparison`, eq. 9 and eq. 19), the leave-one-rate-out verdict and the
model the fit returned. Every number shown comes from pihyst's summaries
(:meth:`pihyst.rate.RateFitResult.summary`); the error in output units is the summary's %
of the record's range times that range. Every string from outside (file names, column
headers, units, pihyst's messages, which quote them) goes through :func:`app.markup.text`.

The comparison's models are read from the summary generically: every list ``<model>_pct``
with one number per record is a model's in-sample error, ``loro_<model>_pct`` its
leave-one-rate-out error; so a model pihyst adds to :class:`~pihyst.rate.RateComparison`
appears here without new code.
"""

from __future__ import annotations

import numpy as np

from . import figures
from .markup import text as esc
from .transport import Figure
from .view_types import Snapshot

__all__ = ["comparison_models", "rate_comparison_note", "rate_records_note", "rate_view"]

#: Readable names of the models pihyst's comparison names today; others are shown by their key.
MODEL_LABELS = {"rate_independent": "rate-independent (eq. 9)", "rate_dependent": "rate-dependent (eq. 19)"}
#: Keys under which a comparison may name the model it chose (shown as the model returned).
CHOSEN_KEYS = ("chosen", "chosen_model", "choice", "selected")
#: Keys of the comparison summary shown in their own place (or not at all).
_SHOWN = frozenset(("names", "rates", "skips", "output_range", "verdict", "structure_from", "c_zero",
                    "rate_terms_earned"))


def rate_view(s: Snapshot) -> tuple[Figure, str]:
    """Slopes against rate with their lines (chapter Fig. 11), from the session's rate fit."""
    rf = s.rate_fit
    if not rf:
        return (figures.message("Slopes against actuation rate (chapter Fig. 11)",
                                "no results yet — press Identify rate dependence on the actuator"),
                "No rate identification in this session yet: press *Identify rate dependence on "
                "the actuator* above (or run the rate-identification experiment), or upload "
                "records at several rates and press *Fit rate model from these records*.")
    current = None
    if s.model.kind == "rate-dependent-pi":
        v = np.linspace(0.0, max(rf["rates"]), 50)
        current = (v, s.model.slopes_at(v))
    fig = figures.rate(rf["rates"], rf["slopes_per_rate"], rf["intercepts"], rf["coefficients"],
                       rf["r_squared"], current=current)
    r2 = ", ".join(f"{v:.3f}" for v in rf["r_squared"])
    source = "records" if rf.get("comparison") else "constant-rate records"
    return fig, (f"{len(rf['rates'])} {source}, {rf['n_play']} slopes; R^2 per "
                 f"slope: {r2}. Dashed: the current model's W_hat + c v (the c_i sliders).")


def rate_records_note(records: dict | None) -> str:
    """The uploaded rate records as markdown: each one's name, rows and measured rate."""
    if not records or not records.get("records"):
        return ("No rate records yet: upload records of one actuator at several rates (one file "
                "per record, the same columns in each).")
    iu, ou = esc(records["input_unit"]), esc(records["output_unit"])
    cols = (f"input column {esc(records['input_column'])} ({iu}), output column "
            f"{esc(records['output_column'])} ({ou})")
    if records.get("time_column") is not None:
        cols += f", time column {esc(records['time_column'])}"
    rows = "".join(f"| {esc(r['name'])} | {int(r['rows'])} | {float(r['rate']):.4g} |\n"
                   for r in records["records"])
    return (f"**{len(records['records'])} rate record(s)**, dt = {float(records['dt']):.6g} s; "
            f"{cols}. Rate: measured on the moving part after the automatic skip (rests and "
            f"holds left out, eq. 16).\n\n| record | rows | rate ({iu}/s) |\n|---|---|---|\n{rows}")


def comparison_models(comparison: dict) -> list[str]:
    """The models of a comparison summary: the keys ``<model>_pct`` holding one number per record."""
    n = len(comparison.get("names", ()))
    return [k[:-4] for k, v in comparison.items()
            if k.endswith("_pct") and not k.startswith("loro_") and isinstance(v, list) and len(v) == n]


def _label(model: str) -> str:
    return MODEL_LABELS.get(model, esc(model.replace("_", " ")))


def _pct(v) -> str:
    return "" if v is None else f"{float(v):.4g}"


def _cell(pct, span: float) -> str:
    """``rms unit (pct %)`` of one record and one model; blank without a number."""
    if pct is None:
        return ""
    return f"{float(pct) / 100.0 * span:.4g} ({float(pct):.4g} %)"


def rate_comparison_note(records: dict | None) -> str:
    """Each rate record's error for every model of the fit from these records, as markdown.

    One row per record; per model, the in-sample rms error in output units and in % of the
    record's output range after its skip, and the leave-one-rate-out % where the fit has it.
    Then the verdict, which model the fit returned, and the fit's other remarks.
    """
    fit = (records or {}).get("fit")
    if not fit or not fit.get("comparison"):
        return "No rate model fitted from these records yet."
    cmp = fit["comparison"]
    ou = esc(records["output_unit"])
    iu = esc(records["input_unit"])
    models = comparison_models(cmp)
    loro = [m for m in models if isinstance(cmp.get(f"loro_{m}_pct"), list)]
    head = ["record", f"rate ({iu}/s)", f"range ({ou})"]
    head += [f"{_label(m)}: rms {ou} (% of range)" for m in models]
    head += [f"{_label(m)}: leave-one-rate-out %" for m in loro]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, name in enumerate(cmp["names"]):
        span = float(cmp["output_range"][k])
        cells = [esc(name), f"{float(cmp['rates'][k]):.4g}", f"{span:.4g}"]
        cells += [_cell(cmp[f"{m}_pct"][k], span) for m in models]
        cells += [_pct(cmp[f"loro_{m}_pct"][k]) for m in loro]
        lines.append("| " + " | ".join(cells) + " |")
    chosen = next((cmp[k] for k in CHOSEN_KEYS if isinstance(cmp.get(k), str)), None)
    if chosen is not None:
        returned = _label(chosen) if chosen in models else esc(chosen, max_chars=1000)
    elif cmp.get("c_zero"):
        returned = ("the rate-independent joint fit with c = 0 (the rate terms did not lower the "
                    "in-sample error)")
    else:
        returned = "the rate-dependent joint fit"
    extra = [f"{esc(k.replace('_', ' '))}: {esc(v, max_chars=1000)}" for k, v in cmp.items()
             if k not in _SHOWN and k not in CHOSEN_KEYS and isinstance(v, str)]
    notes = [f"**Verdict:** {esc(cmp.get('verdict', ''), max_chars=1000)}.",
             f"**Model returned:** {returned}; structure from {esc(cmp.get('structure_from', ''))}.",
             *extra]
    return ("**Per-record error, fitted jointly on these records** (after each record's "
            "automatic skip):\n\n" + "\n".join(lines) + "\n\n" + " ".join(notes))
