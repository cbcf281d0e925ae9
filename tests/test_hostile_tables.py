"""Issue 17, part E: hostile and careless tables, time columns and JSON documents.

Each case was accepted before (a memory blow-up, a silent wrong sample period, a header read as
a sample, a repeated key silently dropped); each is now a one-line DataError (or the reader's
own PihystError) that names the row, the numbers and the fix.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import pihyst
from pihyst.errors import DataError, ModelFileError, PihystError
from pihyst.files import _datasets as datasets
from pihyst.files import _safe_read as pio
from pihyst.files._tables import (
    MAX_COLUMNS,
    load_record,
    read_table,
    sample_period,
    time_column,
    time_unit,
)

ROWS = "\n".join(f"{i},{i % 7},{i % 5}" for i in range(15000))


def _refused_fast(data: bytes, match: str, seconds: float = 1.0) -> None:
    start = time.perf_counter()
    with pytest.raises(DataError, match=match):
        read_table(data, name="t.csv")
    assert time.perf_counter() - start < seconds


# -- widths and cells: checked before pandas builds a frame ---------------------------------

def test_a_wide_first_row_is_refused_at_once_with_its_line_and_field_count():
    """One row of 20,000 fields over a 3-column table took 82 s and 2.5 GB."""
    wide = ",".join(["1"] * 20000)
    _refused_fast((wide + "\n" + ROWS).encode(), "t.csv line 1 has 20000 fields; a table may have at "
                  f"most {MAX_COLUMNS} columns")
    _refused_fast(("# made by hand\n\n" + wide.replace("1", "a") + "\n" + ROWS).encode(),
                  "line 3 has 20000 fields")


def test_a_wide_later_row_is_refused_with_its_line():
    wide = ",".join(["1"] * 20000)
    lines = ["# comment", "", "a,b,c", "# another"] + [f"{i},{i},{i}" for i in range(10)] + [wide]
    _refused_fast(("\n".join(lines) + "\n" + ROWS).encode(),
                  "t.csv line 15 has 20000 fields but the first row has 3")
    _refused_fast((ROWS + "\n" + wide).encode(), "line 15001 has 20000 fields but the first row has 3")


def test_a_wide_header_over_short_rows_cannot_fill_the_memory():
    """Short rows are padded to the first row's width: the cells are bounded, not the rows."""
    header = ",".join(f"c{i}" for i in range(MAX_COLUMNS))
    first = ",".join(["1"] * MAX_COLUMNS)
    _refused_fast((header + "\n" + first + "\n" + "1\n" * 1_000_000).encode(),
                  f"more than 62500 rows of {MAX_COLUMNS} columns; the limit is 16000000 cells",
                  seconds=10.0)


def test_a_header_narrower_or_wider_than_the_data_is_refused():
    """pandas read 'a,b' over 3 fields with the first column as the index: every value shifted."""
    with pytest.raises(DataError, match=r"names 2 columns but the data rows have 3 field\(s\)"):
        read_table(("a,b\n" + ROWS).encode())
    with pytest.raises(DataError, match=r"names 3 columns but the data rows have 4 field\(s\)"):
        read_table(("a,b,c\n" + ROWS.replace("\n", ",\n")).encode())
    with pytest.raises(DataError, match="names column 'x' twice"):
        read_table(("x,x,z\n" + ROWS).encode())


def test_a_comment_after_the_first_row_does_not_choose_the_separator():
    df = read_table(("0.5 3 2 # made with a, b\n" + ROWS.replace(",", " ")).encode())
    assert list(df.columns) == ["1", "2", "3"] and df.shape == (15001, 3)


# -- the header row -------------------------------------------------------------------------

def test_a_row_of_column_numbers_is_a_header():
    for head in ("1,2,3", "0,1,2"):
        df = read_table((head + "\n" + ROWS).encode())
        assert list(df.columns) == ["1", "2", "3"] and df.shape[0] == 15000
        assert df.iloc[0].tolist() == [0, 0, 0]


def test_a_numeric_first_row_far_from_the_data_is_refused():
    with pytest.raises(DataError, match=r"first row of t.csv \(line 1: 100, 200, 300\) does not look "
                                        r"like a sample: column 2 is 200 there but between 0 and 6"):
        read_table(("100,200,300\n" + ROWS).encode(), name="t.csv")
    df = read_table(("100,200,300\n" + ROWS).encode(), header=False)  # the caller says it is data
    assert df.shape[0] == 15001
    df = read_table(("100,200,300\n" + ROWS).encode(), header=True)
    assert list(df.columns) == ["100", "200", "300"]


def test_a_numeric_first_row_like_the_data_is_a_sample():
    df = read_table(("0.5,3,2\n" + ROWS).encode())
    assert df.shape == (15001, 3) and df.iloc[0].tolist() == [0.5, 3, 2]


def test_the_shipped_records_still_load():
    ntu = datasets.load("ntu-p885")
    assert ntu.x.size == 8027 and ntu.dt == 0.005
    smart = datasets.load("smarthysteresis-150v-1hz")
    assert smart.x.size == 50001 and smart.dt == pytest.approx(2e-4, rel=1e-9)
    rec = load_record(datasets.path("smarthysteresis-150v-1hz"), input_col=4, output_col=3, time_col=2)
    assert rec.dt == pytest.approx(2e-4, rel=1e-9)


# -- time columns ---------------------------------------------------------------------------

T = np.arange(8000) * 0.005  # 200 Hz


def _table(t, name="time"):
    x = np.sin(2 * np.pi * T[: t.size])
    rows = (f"{float(a)!r},{float(b)!r},{float(b)!r}" for a, b in zip(t, x, strict=True))
    return (f"{name},x,z\n" + "\n".join(rows)).encode()


def test_a_gap_in_the_time_column_is_refused_with_its_row_and_size():
    """A 2.5 s gap moved the identified delay from 19.8 to 36 ms without a word."""
    t = T.copy()
    t[811:] += 2.5
    with pytest.raises(DataError, match=r"time column 'time' has a gap of 2.505 s at data row 812 "
                                        r"\(from 4.05 s to 6.555 s; median step 5 ms"):
        load_record(_table(t), input_col="x", output_col="z", time_col="time")
    with pytest.raises(DataError, match=r"gap of 2\.505 s at data row 812"):
        time_column(read_table(_table(t)))


def test_a_change_of_sample_rate_is_refused():
    """200 Hz then 100 Hz multiplied the hold-out error by 4."""
    t = np.concatenate([T[:4000], T[4000] + np.arange(4000) * 0.01])
    with pytest.raises(DataError, match=r"gap of 10 ms at data row 4002 .*median step 5 ms"):
        sample_period(t, name="t")
    t = np.concatenate([T[:4000], T[3999] + np.arange(1, 4001) / 190])  # 200 Hz then 190 Hz
    with pytest.raises(DataError, match=r"not a uniform sampling: data row .* off the uniform step"):
        sample_period(t, name="t")
    with pytest.raises(DataError, match=r"short step of 1 ms at data row 3"):
        sample_period([0.0, 0.005, 0.006, 0.011, 0.016, 0.021], name="t")


def test_a_time_column_in_milliseconds():
    """Times in ms gave dt = 5 s and a creep time constant of 40,135 s without a word."""
    with pytest.raises(DataError, match=r"sample period of 5 s, outside the 1e-07 to 1 s of piezo "
                                        r"sampling: if the times are in milliseconds, divide them by "
                                        r"1000 or name the column time_ms"):
        load_record(_table(T * 1000), input_col="x", output_col="z", time_col="time")
    for name in ("time_ms", "t (ms)", "Time [ms]", "time/ms"):
        assert load_record(_table(T * 1000, name), input_col="x", time_col=name).dt == pytest.approx(0.005)
    assert time_column(read_table(_table(T * 1000, "time_ms"))) == ("time_ms", pytest.approx(0.005))
    assert load_record(_table(T * 1e6, "t_us"), input_col="x", time_col=1).dt == pytest.approx(0.005)
    # the caller vouches for an unusual period by giving it as a number too
    assert load_record(_table(T * 1000), input_col="x", time_col="time", dt=5.0).dt == 5.0
    with pytest.raises(DataError, match=r"dt 0\.005 s disagrees with the sample period of time column"):
        load_record(_table(T * 1000), input_col="x", time_col="time", dt=0.005)
    assert (time_unit("time_ms"), time_unit("t_s"), time_unit("t (us)"), time_unit("x_V")) == \
        (1e-3, 1.0, 1e-6, None)


def test_rounded_time_stamps_are_a_uniform_sampling():
    t = np.round(np.arange(9000) / 3000, 4)  # 3 kHz written with 4 decimals: steps of 0.3 and 0.4 ms
    assert sample_period(t, name="t") == pytest.approx(1 / 3000, rel=1e-4)


def test_a_time_column_that_goes_back_is_refused_with_its_row():
    with pytest.raises(DataError, match=r"does not increase at data row 3 \(from 0.01 to 0.01 s\)"):
        sample_period([0.0, 0.01, 0.01, 0.02], name="t")


def test_an_absurd_dt_is_refused():
    for dt in (1e-300, 0.0, -1.0, float("nan"), float("inf"), 1e9):
        with pytest.raises(DataError, match="the sample period dt must be between 1e-09 and 1000 s"):
            load_record(_table(T), input_col="x", dt=dt)
    with pytest.raises(DataError, match="must be a number of seconds"):
        load_record(_table(T), input_col="x", dt="fast")


# -- JSON: every key once -------------------------------------------------------------------

def test_parse_json_refuses_repeated_keys_with_their_path():
    cases = [
        ('{"a": 1, "a": 2}', '"a" twice at the top level'),
        ('{"model": {"play": {"r": [0], "w": [1], "r": [2]}}}', '"r" twice in model.play'),
        ('{"x": [{"b": 1}, [{"k": 1, "k": 2}]]}', '"k" twice in x\\[1\\]\\[0\\]'),
        ('{"odd key": {"q": 1, "q": 1}}', '"q" twice in \\["odd key"\\]'),
        ('{"a": {"\\n<b>": 1, "\\n<b>": 2}}', '"\\\\n<b>" twice in a;'),  # one line, escaped
    ]
    for text, message in cases:
        with pytest.raises(PihystError, match=message):
            pio.parse_json(text, what="doc")
    assert pio.parse_json('{"a": {"b": 1}, "b": {"a": 2}}', what="doc") == {"a": {"b": 1}, "b": {"a": 2}}


def test_a_model_file_with_a_repeated_key_is_refused():
    doc = pihyst.files.modelfile.model_to_dict(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]))
    text = json.dumps(doc)
    twice = text[:-1] + ', "kind": ' + json.dumps(doc["kind"]) + "}"
    with pytest.raises(ModelFileError, match='the model file has the key "kind" twice at the top level'):
        pihyst.files.modelfile.loads(twice)


def test_a_session_with_a_repeated_key_is_refused():
    from app import session
    from app.errors import SessionError

    with pytest.raises(SessionError, match='the session has the key "amplitude" twice in excitation'):
        session.loads('{"excitation": {"amplitude": 1, "amplitude": 2}}')
