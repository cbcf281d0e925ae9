"""Reading a batch summary or a sweep table back: CSV or JSON rows, checked, as a DataFrame.

The workbench opens these files (``summary.csv``/``summary.json`` of :func:`pihyst.fleet.fit_batch`,
``table.csv``/``table.json`` of a sweep) to plot their columns.

Examples
--------
>>> t = read_result_table(b"record,train_rmse_pct\\na,0.5\\nb,0.7\\n", name="summary.csv")
>>> numeric_columns(t)
['train_rmse_pct']
"""

from __future__ import annotations

import io

import pandas as pd

from ..errors import DataError
from ..files._safe_read import check_size, decode_text, parse_json

__all__ = ["MAX_TABLE_BYTES", "numeric_columns", "read_result_table"]

MAX_TABLE_BYTES = 50 * 2**20
MAX_ROWS = 1_000_000


def read_result_table(data: bytes, *, name: str) -> pd.DataFrame:
    """A table from the bytes of a CSV file or a JSON list of row objects (by ``name``'s suffix).

    Raises
    ------
    DataError
        Over :data:`MAX_TABLE_BYTES`, not UTF-8, not a table of rows, empty or over
        :data:`MAX_ROWS` rows.
    """
    check_size(data, what=name, max_bytes=MAX_TABLE_BYTES, error=DataError)
    text = decode_text(data, what=name, error=DataError)
    if name.lower().endswith(".json"):
        rows = parse_json(text, what=name, error=DataError)
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise DataError(f"{name} must be a JSON list of row objects (a summary.json or table.json)")
        table = pd.DataFrame(rows)
    else:
        try:
            table = pd.read_csv(io.StringIO(text))
        except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as e:
            raise DataError(f"{name} is not a CSV table: {' '.join(str(e).split())[:200]}") from None
    if table.empty or not len(table.columns):
        raise DataError(f"{name} holds no rows")
    if len(table) > MAX_ROWS:
        raise DataError(f"{name} has {len(table)} rows; at most {MAX_ROWS}")
    return table


def numeric_columns(table: pd.DataFrame) -> list[str]:
    """The columns holding numbers (what can be plotted on an axis)."""
    return [str(c) for c in table.columns
            if pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c])]
