"""Lag between a measured output and its input: parsing it and aligning the two records.

A measured output typically follows the actuator input by a few samples (sensor and
amplifier delay). Identification (chapter eq. 10) compares the model's output for
``x(k)`` with the measured ``z(k + lag)``, so both records are cut to the samples where
that pair exists. The lag is a whole number of samples here; a fractional delay in
seconds would be a further keyword of :func:`align` beside ``lag``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DataError
from ..validate import integer, is_number

#: The text that asks the fit to choose the lag itself.
AUTO = "auto"


def align(x, z, lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Pair the input ``x(k)`` with the output ``z(k + lag)`` that follows it by ``lag`` samples.

    Parameters
    ----------
    x, z : array_like
        Input and measured output, one sample each per time step (same length).
    lag : int
        Samples by which the output follows the input, ``0 <= lag < len(x)``.

    Returns
    -------
    xa, za : numpy.ndarray
        ``x[:len(x) - lag]`` and ``z[lag:]``, views of the same length.

    Raises
    ------
    DataError
        When ``x`` and ``z`` differ in length or ``lag`` is not an integer in range.

    Examples
    --------
    >>> xa, za = align([0.0, 1.0, 2.0, 3.0], [9.0, 0.0, 1.0, 2.0], 1)
    >>> xa.tolist(), za.tolist()
    ([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    """
    x = np.asarray(x)
    z = np.asarray(z)
    if x.shape[:1] != z.shape[:1]:
        raise DataError(f"the input and output must have the same length; got {len(x)} and {len(z)}")
    n = x.shape[0]
    lag = integer("lag", lag, minimum=0, error=DataError)
    if n and lag >= n:
        raise DataError(f"`lag` must be below the record length {n}; got {lag}")
    return x[: n - lag], z[lag:]


def parse_lag(value, *, max_lag: int | None) -> int | str:
    """A lag as given by a user: ``"auto"``, a whole number of samples, or its text.

    Parameters
    ----------
    value : str or int
        ``"auto"`` (any case, surrounding blanks ignored), a non-negative integer (Python or
        numpy), or a string of one (``"7"``, ``"7.0"``).
    max_lag : int or None
        The largest lag accepted (for ``"auto"`` the largest lag tried); ``None`` for no bound.

    Returns
    -------
    int or str
        The lag in samples, or ``"auto"``.

    Raises
    ------
    DataError
        When ``value`` is neither ``"auto"`` nor a whole number of samples in ``[0, max_lag]``;
        the message quotes it.

    Examples
    --------
    >>> parse_lag(" Auto ", max_lag=50), parse_lag("7", max_lag=50), parse_lag(3, max_lag=None)
    ('auto', 7, 3)
    """
    if max_lag is not None:
        max_lag = integer("max_lag", max_lag, minimum=0, error=DataError)
    what = "a whole number of samples >= 0 or 'auto'"
    if isinstance(value, str):
        text = value.strip().lower()
        if text == AUTO:
            return AUTO
        try:
            number = float(text)
        except ValueError:
            raise DataError(f"the lag must be {what}; got {value!r}") from None
        if not (math.isfinite(number) and number.is_integer() and number >= 0):
            raise DataError(f"the lag must be {what}; got {value!r}")
        lag = int(number)
    elif is_number(value) and float(value).is_integer() and value >= 0:
        lag = int(value)
    else:
        raise DataError(f"the lag must be {what}; got {value!r}")
    if max_lag is not None and lag > max_lag:
        raise DataError(f"the lag must be at most {max_lag} samples; got {value!r}")
    return lag
