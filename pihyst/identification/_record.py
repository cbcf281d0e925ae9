"""One measured record for identification: input, output, sample period, name and skip.

:func:`pihyst.fit` takes either the two arrays of one record (``fit(x, z, dt=...)``) or a list
of :class:`Record` objects (``fit([rec_a, rec_b])``), which it identifies jointly
(docs/identification.md). A record is checked when it is made: 1-D input and output of the
same length, finite, usable numbers, a plausible sample period and a valid skip.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import DataError, PihystError
from ..files._tables import check_usable, load_record
from ..validate import is_number, sample_period

__all__ = ["Record", "check_arrays", "check_skip"]

AUTO = "auto"


def check_arrays(x, z, name: str = "") -> tuple[np.ndarray, np.ndarray]:
    """``x`` and ``z`` as contiguous float arrays, or a :class:`DataError` saying what to fix."""
    where = f" of record {name!r}" if name else ""
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if x.ndim != 1 or z.ndim != 1:
        raise DataError(f"input and output{where} must be 1-D; got shapes {x.shape} and {z.shape}")
    if x.size != z.size:
        raise DataError(f"input and output{where} must have the same length; got {x.size} and {z.size}")
    for what, a in (("input", x), ("output", z)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"the {what}{where} has {bad.size} non-finite value(s) (NaN or inf), first at sample "
                f"{bad[0]}; clean or drop those rows"
            )
        check_usable(a, what)
    return np.ascontiguousarray(x), np.ascontiguousarray(z)


def check_skip(skip) -> int | str:
    """``"auto"`` or a whole number of samples >= 0, else a :class:`PihystError`."""
    if isinstance(skip, str):
        if skip.strip().lower() != AUTO:
            raise PihystError(f'`skip` must be "auto" or a number of samples >= 0; got {skip!r}')
        return AUTO
    if isinstance(skip, bool) or not is_number(skip) or int(skip) != skip or skip < 0:
        raise PihystError(f'`skip` must be "auto" or a non-negative number of samples; got {skip!r}')
    return int(skip)


@dataclass(frozen=True, eq=False)
class Record:
    """A measured record: input ``x``, output ``z`` (same length), sample period ``dt`` (s).

    Parameters
    ----------
    x, z : array_like
        Measured input and output, one sample each per ``dt``.
    dt : float
        Sample period in seconds.
    name : str
        A label for reports (a file name, a session).
    skip : int or "auto"
        Samples of start-up transient left out of the fit (the model still runs over them), or
        ``"auto"``: the automatic rule of :func:`pihyst.identification.auto_skip`, applied to
        this record alone.
    """

    x: np.ndarray
    z: np.ndarray
    dt: float
    name: str = ""
    skip: int | str = AUTO

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise PihystError(f"a record's `name` must be text; got {self.name!r}")
        x, z = check_arrays(self.x, self.z, self.name)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "dt", sample_period(self.dt, error=PihystError))
        object.__setattr__(self, "skip", check_skip(self.skip))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.x.size)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.n * self.dt

    @classmethod
    def from_file(cls, source: str | os.PathLike | bytes, *, input_col: int | str, output_col: int | str,
                  time_col: int | str | None = None, dt: float | None = None, name: str | None = None,
                  skip: int | str = AUTO) -> Record:
        """Read a record from a data table (:func:`pihyst.files.load_record`).

        ``dt`` or ``time_col`` gives the sample period; ``name`` defaults to the file's name.
        """
        rec = load_record(source, input_col=input_col, output_col=output_col, time_col=time_col, dt=dt)
        if name is None:
            name = os.path.basename(os.fsdecode(source)) if isinstance(source, (str, os.PathLike)) else ""
        return cls.from_table(rec, name=name, skip=skip)

    @classmethod
    def from_table(cls, rec, *, name: str = "", skip: int | str = AUTO) -> Record:
        """From a record read by :func:`pihyst.files.load_record` (it must have an output)."""
        if rec.z is None:
            raise DataError("the record has no output column; identification needs one")
        return cls(x=rec.x, z=rec.z, dt=rec.dt, name=name, skip=skip)

    @classmethod
    def from_dataset(cls, dataset: str, *, skip: int | str = AUTO) -> Record:
        """A shipped record (:mod:`pihyst.files.datasets`), named by its data-set name."""
        from ..files import _datasets as datasets

        d = datasets.load(dataset)
        return cls(x=d.x, z=d.z, dt=d.dt, name=dataset, skip=skip)

    def part(self, start: int, stop: int | None = None, *, name: str | None = None,
             skip: int | str = AUTO) -> Record:
        """Samples ``[start, stop)`` as a record of their own (for cross-record checks)."""
        x, z = self.x[start:stop], self.z[start:stop]
        label = name if name is not None else f"{self.name}[{start}:{'' if stop is None else stop}]"
        return Record(x=x, z=z, dt=self.dt, name=label, skip=skip)
