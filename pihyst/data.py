"""Reading measured records: CSV or whitespace-separated tables, with clear errors.

Used by the CLI and the workbench alike. Columns are chosen by 1-based number (as in the
data sets' descriptions: "column 1 is the input") or by header name.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DataError

MAX_BYTES = 50 * 1024 * 1024


@dataclass(frozen=True, eq=False)
class Record:
    """A measured (input, output) record with its sample period."""

    x: np.ndarray
    z: np.ndarray | None
    dt: float
    input_name: str
    output_name: str | None


def _text(source: str | os.PathLike | bytes, name: str | None) -> tuple[str, str]:
    if isinstance(source, (bytes, bytearray)):
        label = name or "upload"
        if len(source) > MAX_BYTES:
            raise DataError(
                f"{label} is {len(source) / 2**20:.1f} MB; the limit is {MAX_BYTES // 2**20} MB. "
                "Decimate or trim the record first"
            )
        raw = bytes(source)
    else:
        path = Path(source)
        label = name or str(path)
        try:
            size = path.stat().st_size
        except OSError as e:
            raise DataError(f"cannot read {label}: {e.strerror}") from None
        if size > MAX_BYTES:
            raise DataError(
                f"{label} is {size / 2**20:.1f} MB; the limit is {MAX_BYTES // 2**20} MB. "
                "Decimate or trim the record first"
            )
        raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig"), label
    except UnicodeDecodeError:
        raise DataError(f"{label} is not a text table (it is not UTF-8 text)") from None


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def read_table(source: str | os.PathLike | bytes, *, name: str | None = None) -> pd.DataFrame:
    """Read a CSV (``,`` ``;`` or tab) or whitespace-separated table; a header row is detected.

    Columns without a header are named ``"1"``, ``"2"``, ... (1-based).
    """
    text, label = _text(source, name)
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{label} is empty")
    first = lines[0]
    sep = next((s for s in (",", "\t", ";") if s in first), None)
    tokens = [t.strip() for t in (first.split(sep) if sep else first.split())]
    header = 0 if any(t and not _is_number(t) for t in tokens) else None
    try:
        df = pd.read_csv(
            io.StringIO(text), sep=sep if sep else r"\s+", header=header, comment="#",
            skip_blank_lines=True, engine="c",
        )
    except (pd.errors.ParserError, ValueError) as e:
        msg = str(e).strip().splitlines()[-1]
        raise DataError(f"{label} is not a well-formed table: {msg}") from None
    if header is None:
        df.columns = [str(i + 1) for i in range(df.shape[1])]
    else:
        df.columns = [str(c).strip() for c in df.columns]
    if df.shape[0] < 2:
        raise DataError(f"{label} has {df.shape[0]} data row(s); a record needs many samples")
    return df


def column(df: pd.DataFrame, spec: int | str, *, role: str = "column") -> tuple[np.ndarray, str]:
    """One numeric column by 1-based number or name; NaN and text are reported, not passed on."""
    names = list(df.columns)
    key = str(spec).strip()
    if key not in names:
        if key.isdigit() and 1 <= int(key) <= len(names):
            key = names[int(key) - 1]
        else:
            raise DataError(
                f"no {role} {spec!r}: the table has {len(names)} columns "
                f"({', '.join(names[:12])}{', ...' if len(names) > 12 else ''}); give a 1-based "
                "number or a header name"
            )
    raw = df[key]
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        example = raw.iloc[bad[0]]
        what = "empty" if pd.isna(example) else f"{str(example)[:30]!r}"
        raise DataError(
            f"{role} {key!r} has {bad.size} non-numeric, missing or infinite value(s) of "
            f"{values.size}; first at data row {bad[0] + 1} ({what}). Fix or drop those rows, "
            "or choose another column"
        )
    return values, key


def load_record(
    source: str | os.PathLike | bytes,
    *,
    input_col: int | str,
    output_col: int | str | None = None,
    time_col: int | str | None = None,
    dt: float | None = None,
    name: str | None = None,
) -> Record:
    """Read a record: input (and output) columns, and the sample period from ``dt`` or a time column."""
    df = read_table(source, name=name)
    x, xn = column(df, input_col, role="input column")
    z, zn = (None, None) if output_col is None else column(df, output_col, role="output column")
    if time_col is not None:
        t, _ = column(df, time_col, role="time column")
        steps = np.diff(t)
        if not np.all(steps > 0):
            raise DataError("the time column must be strictly increasing")
        dt_t = float(np.median(steps))
        if dt is not None and not np.isclose(dt, dt_t, rtol=1e-3):
            raise DataError(f"--dt {dt} disagrees with the time column's sample period {dt_t:.6g}")
        dt = dt_t
    if dt is None:
        dt = 1e-3
    if not (np.isfinite(dt) and dt > 0):
        raise DataError(f"the sample period dt must be positive; got {dt}")
    return Record(x=x, z=z, dt=float(dt), input_name=xn, output_name=zn)


_TIME_NAMES = re.compile(r"^(t|time|times|timestamp|sec|seconds|t_s|time_s|time \(s\)|t \(s\))$",
                         re.IGNORECASE)
_UNIT = re.compile(r"(?:[\s_(\[])(um|µm|μm|mm|nm|m|v|mv|kv|s|ms)[)\]]?$", re.IGNORECASE)


def time_column(df: pd.DataFrame) -> tuple[str, float] | None:
    """The table's time column and its sample period, if it has one.

    A time column is named like one (``t``, ``time``, ``time_s``...) or is the first column,
    and is strictly increasing with nearly uniform steps (every step within 1 % of the
    median). Returns ``(name, dt)`` with ``dt`` the median step, else ``None``.
    """
    names = list(df.columns)
    cands = [c for c in names if _TIME_NAMES.match(str(c).strip())] + names[:1]
    for c in cands:
        try:
            t, name = column(df, c, role="time column")
        except DataError:
            continue
        steps = np.diff(t)
        if steps.size == 0 or not np.all(steps > 0):
            continue
        dt = float(np.median(steps))
        if np.all(np.abs(steps - dt) <= 0.01 * dt):
            return name, dt
    return None


def unit_of(name: str) -> str | None:
    """The unit in a column name such as ``"x_V"``, ``"z (um)"`` or ``"disp [µm]"``, else None."""
    m = _UNIT.search(str(name).strip())
    if not m:
        return None
    u = m.group(1)
    if u.lower() in ("µm", "μm", "um"):
        return "um"
    return {"v": "V", "mv": "mV", "kv": "kV"}.get(u.lower(), u.lower())
