"""Reading measured records: CSV or whitespace-separated tables, with clear errors.

Used by the CLI and the workbench alike. Columns are chosen by 1-based number (as in the
data sets' descriptions: "column 1 is the input") or by header name.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import DataError
from .io import check_size, read_bytes

MAX_BYTES = 50 * 1024 * 1024
MAX_SAMPLES = 4_000_000
"""Most data rows a record may have (about 67 min at 1 kHz); a table is refused above it, so
a record loaded anywhere fits a workbench session (see ``app.session.MAX_BYTES``)."""
MAX_MAGNITUDE = 1e30
MIN_MAGNITUDE = 1e-200


@dataclass(frozen=True, eq=False)
class Record:
    """A measured (input, output) record with its sample period."""

    x: np.ndarray
    z: np.ndarray | None
    dt: float
    input_name: str
    output_name: str | None


def _text(source: str | os.PathLike | bytes, name: str | None) -> tuple[str, str]:
    hint = ". Decimate or trim the record first"
    if isinstance(source, (bytes, bytearray, memoryview)):
        label = name or "upload"
        raw = check_size(bytes(source), what=label, max_bytes=MAX_BYTES, error=DataError, hint=hint)
    else:
        label = name or str(source)
        raw = read_bytes(source, what=label, max_bytes=MAX_BYTES, error=DataError, hint=hint)
    try:
        return raw.decode("utf-8-sig"), label
    except UnicodeDecodeError:
        raise DataError(f"{label} is not a text table (it is not UTF-8 text)") from None


def check_usable(x, name: str) -> np.ndarray:
    """``x`` as a float array if its values can be computed with; else a :class:`DataError`.

    Refused: non-finite values, magnitudes over :data:`MAX_MAGNITUDE` (they overflow the
    float32 decimation of plots and the squares of least squares), and records whose nonzero
    values are all below :data:`MIN_MAGNITUDE` in magnitude (subnormal-range numbers: every
    rmse and percentage computed from them is rounding noise). Zeros and constant records
    pass (identification refuses those with its own message).

    Examples
    --------
    >>> check_usable([1e-300, 2e-300], "column 'z'")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pihyst.errors.DataError: column 'z' has values of magnitude at most 2e-300, below 1e-200: ...
    """
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return a
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise DataError(f"{name} has {bad.size} non-finite value(s); first at sample {bad[0]} "
                        f"({a.flat[bad[0]]})")
    top = float(np.max(np.abs(a)))
    if top > MAX_MAGNITUDE:
        i = int(np.argmax(np.abs(a)))
        raise DataError(f"{name} has a value of magnitude {top:.3g} (sample {i}), over "
                        f"{MAX_MAGNITUDE:g}: rescale it (other units) before using it")
    if 0.0 < top < MIN_MAGNITUDE:
        raise DataError(f"{name} has values of magnitude at most {top:.3g}, below {MIN_MAGNITUDE:g}: "
                        "rescale it (other units) before using it")
    return a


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
    if df.shape[0] > MAX_SAMPLES:
        raise DataError(f"{label} has {df.shape[0]} data rows; the limit is {MAX_SAMPLES}. "
                        "Decimate or trim the record first")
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
    return check_usable(values, f"{role} {key!r}"), key


def load_record(
    source: str | os.PathLike | bytes,
    *,
    input_col: int | str,
    output_col: int | str | None = None,
    time_col: int | str | None = None,
    dt: float | None = None,
    name: str | None = None,
) -> Record:
    """Read a record: input (and output) columns, and the sample period from ``dt`` or a time column.

    One of ``dt`` (seconds) and ``time_col`` is required (both: they must agree): a wrong sample
    period silently scales every delay, creep time constant and rate.
    """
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
        raise DataError(
            "the sample period is unknown: give it in seconds (dt=..., CLI --dt SECONDS) or name "
            "a time column (time_col=..., CLI --time-col COLUMN)"
        )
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
