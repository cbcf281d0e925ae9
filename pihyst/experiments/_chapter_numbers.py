"""The chapter's reference numbers (Tables 1 and 5) and results set beside them.

Pure data and pandas: :func:`comparison` is what :meth:`pihyst.experiments.ExperimentResult.comparison`
returns, :func:`chapter_comparison` for ``table1`` and :func:`table5_comparison` for ``table5``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["CHAPTER_TABLE1", "CHAPTER_TABLE5", "chapter_comparison", "comparison", "table5_comparison"]

#: Chapter Table 1 (rmse, max error in um) per frequency and controller.
CHAPTER_TABLE1: dict[str, dict[float, tuple[float, float]]] = {
    "no-model": {1: (1.13, 2.11), 4: (1.12, 2.07), 7: (1.23, 2.24), 10: (1.19, 2.26),
                 13: (1.21, 2.31), 16: (1.30, 2.49), 19: (1.37, 2.61)},
    "rate-independent": {1: (0.25, 0.63), 4: (0.19, 0.67), 7: (0.18, 0.52), 10: (0.14, 0.46),
                         13: (0.19, 0.53), 16: (0.27, 0.59), 19: (0.34, 0.70)},
    "rate-dependent": {1: (0.21, 0.57), 4: (0.16, 0.46), 7: (0.16, 0.50), 10: (0.17, 0.47),
                       13: (0.17, 0.55), 16: (0.17, 0.53), 19: (0.18, 0.59)},
}  # fmt: skip

#: Chapter Table 5: (rmse, max error) in um per signal kind and controller.
CHAPTER_TABLE5: dict[tuple[str, str], tuple[float, float]] = {
    ("triangle", "without mapping"): (0.2580, 0.5478),
    ("triangle", "with mapping"): (0.1544, 0.4222),
    ("linear-motion", "without mapping"): (0.2267, 0.4959),
    ("linear-motion", "with mapping"): (0.1328, 0.3473),
}


def chapter_comparison(table: pd.DataFrame, protocol: str = "steady") -> pd.DataFrame:
    """Measured rmse and max error per frequency and controller beside chapter Table 1."""
    rows = []
    sel = table[table["protocol"] == protocol] if "protocol" in table else table
    for _, r in sel.iterrows():
        ref = CHAPTER_TABLE1.get(r["controller"], {}).get(round(r["frequency_hz"]))
        rows.append(
            {
                "frequency_hz": r["frequency_hz"],
                "controller": r["controller"],
                "rmse_um": r["rmse_um"],
                "chapter_rmse_um": ref[0] if ref else np.nan,
                "max_error_um": r["max_error_um"],
                "chapter_max_error_um": ref[1] if ref else np.nan,
            }
        )
    return pd.DataFrame(rows)


def _kind(signal_label: str) -> str:
    return "triangle" if signal_label.startswith("triangle") else "linear-motion"


def table5_comparison(result) -> pd.DataFrame:
    """A ``table5`` result beside the chapter's Table 5 (um), with the rmse reduction against
    ``without mapping`` on the same signal and a note per row."""
    t = result.table
    rows = []
    for _, r in t.iterrows():
        kind = _kind(r["signal"])
        base = t[(t["signal"] == r["signal"]) & (t["controller"] == "without mapping")]
        reduction = 100.0 * (1.0 - r["rmse_um"] / float(base["rmse_um"].iloc[0])) if len(base) else np.nan
        ref = CHAPTER_TABLE5.get((kind, r["controller"]))
        ref_base = CHAPTER_TABLE5.get((kind, "without mapping"))
        note = ""
        if r["controller"] == "with mapping" and kind == "linear-motion":
            note = (
                "amplitude changes: the chapter's loop-bound map (one x3) does not apply; "
                "input turns planned from the trajectory"
            )
        elif r["controller"] == "exact inverse":
            note = "not in the chapter"
        elif r["controller"].endswith("+ delay"):
            note = "not in the chapter: identified with the loop delay; well-conditioned, no mapping"
        rows.append(
            {
                "signal": r["signal"],
                "controller": r["controller"],
                "rmse_um": r["rmse_um"],
                "max_error_um": r["max_error_um"],
                "rmse_reduction_pct": reduction,
                "chapter_rmse_um": ref[0] if ref else np.nan,
                "chapter_max_error_um": ref[1] if ref else np.nan,
                "chapter_reduction_pct": 100.0 * (1 - ref[0] / ref_base[0]) if ref and ref_base else np.nan,
                "note": note,
            }
        )
    return pd.DataFrame(rows)


def comparison(result) -> pd.DataFrame | None:
    """A result beside the chapter's numbers (``table1``: Table 1, ``table5``: Table 5), else ``None``."""
    if result.spec.name == "table5":
        return table5_comparison(result)
    return chapter_comparison(result.table) if result.spec.name == "table1" else None
