"""Reading measured tables: separators, headers, bad cells, size cap."""

import numpy as np
import pytest

from pihyst.errors import DataError
from pihyst.files._tables import MAX_BYTES, column, load_record, read_table


@pytest.mark.parametrize("sep", [",", ";", "\t", "  "])
def test_separators_and_numbered_columns(sep):
    text = "\n".join(sep.join(f"{i * k}" for k in (1, 2, 3)) for i in range(50))
    df = read_table(text.encode(), name="t.txt")
    assert list(df.columns) == ["1", "2", "3"]
    v, name = column(df, 2)
    assert name == "2" and np.array_equal(v, 2.0 * np.arange(50))


def test_header_row_and_names():
    text = "time,volts,um\n" + "\n".join(f"{i * 0.001},{i % 9},{i % 7}" for i in range(100))
    rec = load_record(text.encode(), input_col="volts", output_col="um", time_col="time")
    assert rec.input_name == "volts" and rec.dt == pytest.approx(1e-3)
    rec = load_record(text.encode(), input_col=2, output_col=3, dt=1e-3)
    assert rec.output_name == "um"


def test_bad_cells_are_reported_with_their_row():
    text = "a,b\n" + "\n".join(f"{i},{'x' if i == 7 else i}" for i in range(30))
    df = read_table(text.encode())
    with pytest.raises(DataError, match=r"'b' has 1 non-numeric.*data row 8 \('x'\)"):
        column(df, "b")
    with pytest.raises(DataError, match="no input column 'c'"):
        load_record(text.encode(), input_col="c")


def test_nan_cells_are_reported():
    text = "\n".join(f"{i},{'nan' if i == 3 else i}" for i in range(30))
    with pytest.raises(DataError, match="non-numeric, missing or infinite"):
        load_record(text.encode(), input_col=1, output_col=2)


def test_too_large_and_not_text():
    with pytest.raises(DataError, match="the limit is 50 MB"):
        read_table(b"1,2\n" * (MAX_BYTES // 4 + 1), name="big.csv")
    with pytest.raises(DataError, match="not a text table"):
        read_table(b"\xff\xfe\x00\x01" * 10)
    with pytest.raises(DataError, match="empty"):
        read_table(b"\n\n")
    with pytest.raises(DataError, match="line 2 has 4 fields but the first row has 2"):
        read_table(b"1,2\n3,4,5,6\n7,8\n")


def test_time_column_must_increase():
    text = "\n".join(f"{t},{t}" for t in [0, 1, 2, 1, 3])
    with pytest.raises(DataError, match=r"does not increase at data row 4 \(from 2 to 1 s\)"):
        load_record(text.encode(), input_col=2, time_col=1)
