"""Lag parsing and output-follows-input alignment (pihyst.identification)."""

import numpy as np
import pytest

from pihyst.errors import DataError
from pihyst.identification._alignment import align, parse_lag


def test_align_pairs_each_input_with_the_output_lag_samples_later():
    x = np.arange(10.0)
    z = np.concatenate([np.zeros(3), x[:-3]])
    xa, za = align(x, z, 3)
    assert np.array_equal(xa, za)
    assert align(x, z, 0)[0].size == 10
    assert align(x, z, np.int64(2))[1].size == 8


@pytest.mark.parametrize(
    ("x", "z", "lag", "match"),
    [
        (np.zeros(5), np.zeros(4), 0, "same length"),
        (np.zeros(5), np.zeros(5), 5, "below the record length 5"),
        (np.zeros(5), np.zeros(5), -1, "-1"),
        (np.zeros(5), np.zeros(5), 1.5, "1.5"),
    ],
)
def test_align_rejects_bad_input(x, z, lag, match):
    with pytest.raises(DataError, match=match):
        align(x, z, lag)


@pytest.mark.parametrize(
    ("value", "expected"),
    [("auto", "auto"), (" AUTO ", "auto"), ("7", 7), ("7.0", 7), (7, 7), (np.int32(4), 4), (3.0, 3)],
)
def test_parse_lag_accepts_auto_integers_and_their_text(value, expected):
    assert parse_lag(value, max_lag=50) == expected


@pytest.mark.parametrize("value", ["-1", "1.5", "seven", "", -2, 2.5, True, None, "nan"])
def test_parse_lag_rejects_and_quotes_the_value(value):
    with pytest.raises(DataError, match="whole number of samples") as e:
        parse_lag(value, max_lag=None)
    assert repr(value) in str(e.value)


def test_parse_lag_bounds_an_explicit_lag():
    assert parse_lag("60", max_lag=None) == 60
    with pytest.raises(DataError, match="at most 50 samples; got '60'"):
        parse_lag("60", max_lag=50)
