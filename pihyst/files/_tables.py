"""Reading measured records: CSV or whitespace-separated tables, with clear errors.

Used by the CLI and the workbench alike. Columns are chosen by 1-based number (as in the
data sets' descriptions: "column 1 is the input") or by header name.

What a table may be, checked before pandas builds anything from it:

- at most :data:`MAX_COLUMNS` columns (the first row sets the width; a later row with more
  fields is refused with its line number), and at most :data:`MAX_FIELDS` cells in all, so
  a wide row or a wide header over many short rows cannot fill the memory;
- at most :data:`MAX_SAMPLES` data rows and :data:`MAX_BYTES` bytes.

The header row (:func:`read_table`): a first row with a text cell is a header; a first row
that numbers three or more columns (``1,2,3`` or ``0,1,2,3``) is a header too, and the columns are named
``"1"``, ``"2"``, ... by position; any other numeric first row is data. Such a first row is
refused when one of its values lies more than the column's whole range outside the range of
the next rows (a header of numbers or a glitch would otherwise be read as a sample).

A time column (:func:`sample_period`) must be a uniform sampling: it must increase, no step
may be 1.5 times the median step or less than 1/1.5 of it (a gap, a change of rate), and no
sample time may be half a sample period off the uniform grid from the first time to the last
(a drifting rate). Its unit comes from its name (``time_ms``, ``t (us)``; seconds otherwise),
and the sample period it gives must lie within :data:`PLAUSIBLE_DT` (times in milliseconds
read as seconds give a period of seconds).
"""

from __future__ import annotations

import csv
import io
import os
import re
import warnings
from dataclasses import dataclass

import numpy as np

from .._lazy import LazyModule
from ..errors import DataError
from ._safe_read import check_size, read_bytes

pd = LazyModule("pandas")  # 0.3 s to import; a fit from arrays reads no table

MAX_BYTES = 50 * 1024 * 1024
MAX_SAMPLES = 4_000_000
"""Most data rows a record may have (about 67 min at 1 kHz); a table is refused above it, so
a record loaded anywhere fits a workbench session (see ``app.session.MAX_BYTES``)."""
MAX_COLUMNS = 256
"""Most columns a table may have (fields of its first row)."""
MAX_FIELDS = 4 * MAX_SAMPLES
"""Most cells a table may have (data rows times columns): a full-length record of four columns."""
MAX_MAGNITUDE = 1e30
MIN_MAGNITUDE = 1e-200
PLAUSIBLE_DT = (1e-7, 1.0)
"""Sample periods (s) a time column may give: 10 MHz down to 1 Hz piezo sampling."""
DT_RANGE = (1e-9, 1e3)
"""Sample periods (s) accepted when given as a number."""
STEP_RATIO = 1.5
"""A time step this many times the median step (or the median this many times the step) is a
gap or a change of sample rate."""
GRID_TOLERANCE = 0.5
"""How far (in sample periods) a sample time may be from the uniform grid."""
HEADER_CHECK_ROWS = 1000
"""Rows after the first that a numeric first row is compared with."""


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


# The first line holding data: not blank and not a comment (what pandas would read first).
_CONTENT_LINE = re.compile(r"(?:^|(?<=[\r\n]))[ \t\f\v]*([^\s#][^\r\n]*)")
_PANDAS_WIDTH = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")


def _line_no(text: str, pos: int) -> int:
    """The 1-based line of ``pos`` (``\\n``, ``\\r\\n`` or old ``\\r`` line ends)."""
    return max(text.count("\n", 0, pos), text.count("\r", 0, pos)) + 1


def _fields(line: str, sep: str | None) -> list[str]:
    """The cells of one line as pandas will see them (quotes honoured, a ``#`` ends the line)."""
    line = line.split("#", 1)[0]
    if sep is None:
        return line.split()
    return [t.strip() for t in next(csv.reader([line], delimiter=sep), [])]


def _column_numbers(tokens: list[str]) -> bool:
    """Whether a first row is the columns' numbers, ``1, 2, ..., N`` or ``0, 1, ..., N-1`` (N >= 3:
    ``1, 2`` is as likely a sample)."""
    if len(tokens) < 3 or not all(t.isdigit() for t in tokens):
        return False
    k = int(tokens[0])
    return k in (0, 1) and [int(t) for t in tokens] == list(range(k, k + len(tokens)))


def _header_names(tokens: list[str], label: str, line: int) -> list[str]:
    names = [t or f"column {i + 1}" for i, t in enumerate(tokens)]
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            raise DataError(f"the header of {label} (line {line}) names column {n[:40]!r} twice "
                            f"(columns {seen[n] + 1} and {i + 1}): give each column its own name")
        seen[n] = i
    return names


def _parse(text: str, *, sep: str | None, label: str, line_offset: int, max_rows: int) -> pd.DataFrame:
    """pandas' C parser on ``text``, headerless, at most ``max_rows`` rows (+1, to tell more)."""
    try:
        with warnings.catch_warnings():  # mixed-type columns are reported by column(), not stderr
            warnings.simplefilter("ignore")
            return pd.read_csv(
                io.StringIO(text), sep=sep if sep else r"\s+", header=None, comment="#",
                skip_blank_lines=True, engine="c", nrows=max_rows + 1,
            )
    except (pd.errors.ParserError, ValueError) as e:
        msg = str(e).strip().splitlines()[-1]
        m = _PANDAS_WIDTH.search(msg)
        if m:
            width, line, saw = (int(g) for g in m.groups())
            raise DataError(f"{label} line {line + line_offset} has {saw} fields but the first row "
                            f"has {width}: every row needs the same columns") from None
        raise DataError(f"{label} is not a well-formed table: {msg}") from None


def _check_first_row(df: pd.DataFrame, label: str, line: int) -> None:
    """Refuse a numeric first row that lies far outside the data below it (see the module)."""
    head = df.iloc[: HEADER_CHECK_ROWS + 1]
    for i, c in enumerate(df.columns):
        v = pd.to_numeric(head[c], errors="coerce").to_numpy(dtype=float)
        rest = v[1:][np.isfinite(v[1:])]
        if rest.size == 0 or not np.isfinite(v[0]):
            continue
        lo, hi = float(rest.min()), float(rest.max())
        span = hi - lo
        if span > 0 and not lo - span <= v[0] <= hi + span:
            row = ", ".join(str(x) for x in df.iloc[0].tolist()[:8])
            raise DataError(
                f"the first row of {label} (line {line}: {row[:80]}) does not look like a sample: "
                f"column {i + 1} is {v[0]:.6g} there but between {lo:.6g} and {hi:.6g} in the next "
                f"{v.size - 1} rows. If it is a header, give its columns names (or start it with "
                "'#'); if it is a glitch, delete that row"
            )


def read_table(source: str | os.PathLike | bytes, *, name: str | None = None,
               header: bool | None = None) -> pd.DataFrame:
    """Read a CSV (``,`` ``;`` or tab) or whitespace-separated table; a header row is detected.

    Parameters
    ----------
    source : a path, or the bytes of the table.
    name : how messages name the table (default: the path, or ``"upload"``).
    header : ``None`` to detect the header row (the rule is in the module's docstring);
        ``True`` if the first row is a header whatever it holds; ``False`` if it is data
        (it is then not compared with the rows below it).

    Returns
    -------
    pandas.DataFrame
        Columns named by the header, or ``"1"``, ``"2"``, ... (1-based) without one.

    Raises
    ------
    DataError
        The table is empty, too large (bytes, rows, columns or cells), not UTF-8, has rows of
        different widths or a repeated header name, or a numeric first row that does not look
        like a sample.

    Examples
    --------
    >>> read_table(b"1,2,3\\n0.5,7,1\\n0.6,8,2\\n").to_dict("list")
    {'1': [0.5, 0.6], '2': [7, 8], '3': [1, 2]}
    """
    text, label = _text(source, name)
    m = _CONTENT_LINE.search(text)
    if m is None:
        raise DataError(f"{label} is empty")
    first, first_line = m.group(1).split("#", 1)[0], _line_no(text, m.start(1))
    sep = next((s for s in (",", "\t", ";") if s in first), None)
    tokens = _fields(first, sep)
    if len(tokens) > MAX_COLUMNS:
        raise DataError(f"{label} line {first_line} has {len(tokens)} fields; a table may have at "
                        f"most {MAX_COLUMNS} columns. Keep only the columns you need")
    detect = header is None
    has_text = any(t and not _is_number(t) for t in tokens)
    numbered = detect and not has_text and _column_numbers(tokens)
    if detect:
        header = has_text or numbered
    width = max(len(tokens), 1)
    max_rows = min(MAX_SAMPLES, MAX_FIELDS // width)
    if header:
        body = text[m.end(1):]
        if _CONTENT_LINE.search(body) is None:
            raise DataError(f"{label} has 0 data row(s); a record needs many samples")
        df = _parse(body, sep=sep, label=label, line_offset=first_line - 1, max_rows=max_rows)
        if df.shape[1] != len(tokens):
            raise DataError(f"the header of {label} (line {first_line}) names {len(tokens)} columns "
                            f"but the data rows have {df.shape[1]} field(s): make them agree")
        df.columns = [str(i + 1) for i in range(df.shape[1])] if numbered else \
            _header_names(tokens, label, first_line)
    else:
        df = _parse(text, sep=sep, label=label, line_offset=0, max_rows=max_rows)
        df.columns = [str(i + 1) for i in range(df.shape[1])]
    if df.shape[0] > max_rows:
        if max_rows == MAX_SAMPLES:
            raise DataError(f"{label} has more than {MAX_SAMPLES} data rows; the limit is {MAX_SAMPLES}. "
                            "Decimate or trim the record first")
        raise DataError(f"{label} has more than {max_rows} rows of {width} columns; the limit is "
                        f"{MAX_FIELDS} cells. Keep only the columns you need, or trim the record")
    if df.shape[0] < 2:
        raise DataError(f"{label} has {df.shape[0]} data row(s); a record needs many samples")
    if detect and not header:
        _check_first_row(df, label, first_line)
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

    One of ``dt`` (seconds, within :data:`DT_RANGE`) and ``time_col`` is required: a wrong
    sample period silently scales every delay, creep time constant and rate. The time column
    is checked by :func:`sample_period`; given both, they must agree (and ``dt`` then vouches
    for a period outside :data:`PLAUSIBLE_DT`).
    """
    if dt is not None:
        dt = _given_dt(dt)
    df = read_table(source, name=name)
    x, xn = column(df, input_col, role="input column")
    z, zn = (None, None) if output_col is None else column(df, output_col, role="output column")
    if time_col is not None:
        t, tn = column(df, time_col, role="time column")
        dt_t = sample_period(t, name=tn, plausible=None if dt is not None else PLAUSIBLE_DT)
        if dt is not None and not np.isclose(dt, dt_t, rtol=1e-3):
            raise DataError(f"dt {dt:g} s disagrees with the sample period of time column {tn!r}, "
                            f"{_seconds(dt_t)}: give one of them, or the right one")
        dt = dt_t
    if dt is None:
        raise DataError(
            "the sample period is unknown: give it in seconds (dt=..., CLI --dt SECONDS) or name "
            "a time column (time_col=..., CLI --time-col COLUMN)"
        )
    return Record(x=x, z=z, dt=float(dt), input_name=xn, output_name=zn)


def _given_dt(dt) -> float:
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise DataError(f"the sample period dt must be a number of seconds; got {dt!r}") from None
    lo, hi = DT_RANGE
    if not (np.isfinite(value) and lo <= value <= hi):
        raise DataError(f"the sample period dt must be between {lo:g} and {hi:g} s; got {value:g}")
    return value


_TIME_NAMES = re.compile(r"^(?:t|time|times|timestamp|elapsed|sec|seconds)"
                         r"(?:\s*[_/]?\s*[(\[]?\s*(s|sec|ms|us|µs|μs|ns)\s*[)\]]?)?$", re.IGNORECASE)
_TIME_SCALES = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9}
_UNIT = re.compile(r"(?:[\s_(\[])(um|µm|μm|mm|nm|m|v|mv|kv|s|ms)[)\]]?$", re.IGNORECASE)


def time_unit(name: str) -> float | None:
    """Seconds per unit of a column named like a time (``t``, ``time_ms``, ``t (us)``), else None.

    Examples
    --------
    >>> time_unit("time_ms"), time_unit("t (s)"), time_unit("Time"), time_unit("volts")
    (0.001, 1.0, 1.0, None)
    """
    m = _TIME_NAMES.match(str(name).strip())
    if m is None:
        return None
    return _TIME_SCALES[(m.group(1) or "s").lower()]


def _seconds(x: float) -> str:
    """A duration for a message, in s, ms, us or ns."""
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if abs(x) >= scale:
            return f"{x / scale:.4g} {unit}"
    return f"{x / 1e-9:.4g} ns"


_SPLIT = ("Split the record there or resample it to a uniform step (or, if only the times jitter and "
          "the samples are uniform, give dt instead of the time column)")


def sample_period(t, *, name: str = "time", plausible: tuple[float, float] | None = PLAUSIBLE_DT) -> float:
    """The sample period, in seconds, of the time column ``t`` named ``name``.

    The one place a sample period is computed from times. ``t`` must be a uniform sampling
    (the rules are in the module's docstring); the unit is read from ``name`` (seconds if it
    names none) and the period is the mean step, from the first time to the last.

    Parameters
    ----------
    t : the times, in the order of the samples.
    name : the column's name: for messages and its unit (``"time_ms"`` is in milliseconds).
    plausible : the range the period must lie in, or None to accept any positive period.

    Raises
    ------
    DataError
        The times do not increase, have a gap or a change of rate, drift off a uniform grid,
        or give an implausible period; the message gives the row and the numbers.

    Examples
    --------
    >>> sample_period([0, 5, 10, 15], name="time_ms")
    0.005
    >>> sample_period([0.0, 0.005, 0.01, 2.51, 2.515], name="t")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pihyst.errors.DataError: time column 't' has a gap of 2.5 s at data row 4 (from 10 ms to ...
    """
    scale = time_unit(name) or 1.0
    t = np.asarray(t, dtype=float) * scale
    what = f"time column {name!r}"
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise DataError(f"{what} needs at least two finite times")
    steps = np.diff(t)
    down = np.flatnonzero(steps <= 0)
    if down.size:
        i = int(down[0])
        raise DataError(f"{what} does not increase at data row {i + 2} (from {t[i]:.6g} to "
                        f"{t[i + 1]:.6g} s): sort the record, or split it where the time starts again")
    median = float(np.median(steps))
    ratio = steps / median
    odd = np.flatnonzero((ratio > STEP_RATIO) | (ratio < 1 / STEP_RATIO))
    if odd.size:
        i = int(odd[0])
        kind = "a gap" if ratio[i] > STEP_RATIO else "a short step"
        raise DataError(
            f"{what} has {kind} of {_seconds(steps[i])} at data row {i + 2} (from {_seconds(t[i])} to "
            f"{_seconds(t[i + 1])}; median step {_seconds(median)}; {odd.size} such step(s)): samples "
            f"are missing or the sample rate changes there. {_SPLIT}"
        )
    dt = float((t[-1] - t[0]) / (t.size - 1))
    off = t - (t[0] + dt * np.arange(t.size))
    j = int(np.argmax(np.abs(off)))
    if abs(off[j]) > GRID_TOLERANCE * dt:
        raise DataError(f"{what} is not a uniform sampling: data row {j + 1} is {abs(off[j]) / dt:.3g} "
                        f"sample periods off the uniform step of {_seconds(dt)} (the sample rate drifts "
                        f"or changes). {_SPLIT}")
    if plausible is not None and not plausible[0] <= dt <= plausible[1]:
        fix = ("if the times are in milliseconds, divide them by 1000 or name the column time_ms"
               if dt > plausible[1] and scale == 1.0
               else "check the times' unit (name the column time_s, time_ms or time_us)")
        raise DataError(f"{what} gives a sample period of {dt:.6g} s, outside the {plausible[0]:g} to "
                        f"{plausible[1]:g} s of piezo sampling: {fix}; or give dt in seconds instead "
                        "of the time column")
    return dt


def time_column(df: pd.DataFrame) -> tuple[str, float] | None:
    """The table's time column and its sample period in seconds, if it has one.

    A column named like a time (``t``, ``time``, ``time_ms``...; see :func:`time_unit`) is
    one, and is checked with :func:`sample_period`: a :class:`DataError` says what is wrong
    with it (a gap, a change of rate, an implausible unit). Without such a name the first
    column is taken if it passes those checks. Returns ``(name, dt)``, else ``None``.
    """
    names = list(df.columns)
    for c in [c for c in names if time_unit(c) is not None]:
        try:
            t, name = column(df, c, role="time column")
        except DataError:
            continue  # a text column named "time" is not one
        return name, sample_period(t, name=name)
    if names:
        try:
            t, name = column(df, names[0], role="time column")
            return name, sample_period(t, name=name)
        except DataError:
            pass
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
