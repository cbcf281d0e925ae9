"""The real measured piezo records that ship with pihyst, by name.

Both records were measured by other groups and are MIT licensed (their sources and licence
lines are in the data folder's ``README.md``). They ship inside the package, so they are
found the same way from a checkout and from an installed wheel.

Examples
--------
>>> from pihyst.files import datasets as ds
>>> ds.names()
['ntu-p885', 'smarthysteresis-150v-1hz']
>>> rec = ds.load("ntu-p885")
>>> rec.dt, rec.input_unit, rec.output_unit, rec.x.size
(0.005, 'V', 'um', 8027)
"""

from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ._tables import load_record

__all__ = ["Dataset", "DatasetInfo", "info", "load", "names", "path"]


@dataclass(frozen=True)
class DatasetInfo:
    """What is known about a shipped record: its file, columns, units and licence."""

    name: str
    file: str
    title: str
    input_col: int
    output_col: int
    time_col: int | None
    dt: float
    input_unit: str
    output_unit: str
    source: str
    licence: str


@dataclass(frozen=True, eq=False)
class Dataset:
    """A shipped record, read: input ``x``, output ``z``, sample period ``dt`` and its description."""

    x: np.ndarray
    z: np.ndarray
    dt: float
    info: DatasetInfo

    @property
    def input_unit(self) -> str:
        return self.info.input_unit

    @property
    def output_unit(self) -> str:
        return self.info.output_unit

    @property
    def columns(self) -> dict[str, int | None]:
        """1-based column numbers of the input, output and time in the file."""
        return {"input": self.info.input_col, "output": self.info.output_col, "time": self.info.time_col}

    @property
    def licence(self) -> str:
        return self.info.licence


_DATASETS = {
    d.name: d
    for d in (
        DatasetInfo(
            name="ntu-p885",
            file="ntu_p885_identification.dat",
            title="NTU PICMA P-885.91 stack, 1 Hz sinusoid, 200 Hz",
            input_col=1,
            output_col=5,
            time_col=None,
            dt=1 / 200,
            input_unit="V",
            output_unit="um",
            source="github.com/yan9a/DiscreteBacklashOperator, "
            "MatLabCode/DiscreteBacklashModel/Model_Vi_Do.dat",
            licence="MIT, Copyright (c) 2019 Yan Naing Aye",
        ),
        DatasetInfo(
            name="smarthysteresis-150v-1hz",
            file="smarthysteresis_150v_1hz.csv",
            title="SmartHysteresis bipolar stack, +-150 V 1 Hz sinusoid, 5 kHz",
            input_col=4,
            output_col=3,
            time_col=2,
            dt=2e-4,
            input_unit="V",
            output_unit="um",
            source="github.com/chandratue/SmartHysteresis, Data/hysteresis_v_150_1hz.csv",
            licence="MIT, Copyright (c) 2023 chandratue",
        ),
    )
}


def _folder() -> Path:
    """The data folder: inside the installed package, or ``static/data`` of a checkout."""
    packaged = importlib.resources.files("pihyst") / "data_files"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "static" / "data"


def names() -> list[str]:
    """Names of the shipped records, sorted."""
    return sorted(_DATASETS)


def info(name: str) -> DatasetInfo:
    """The description of a shipped record; a :class:`DataError` names the known ones."""
    try:
        return _DATASETS[name]
    except (KeyError, TypeError):
        raise DataError(f"no data set named {name!r}; known: {', '.join(names())}") from None


def path(name: str) -> Path:
    """The file of a shipped record."""
    p = _folder() / info(name).file
    if not p.is_file():
        raise DataError(f"data set {name!r} is not installed: {p} is missing (reinstall pihyst)")
    return p


def load(name: str) -> Dataset:
    """Read a shipped record: its input and output columns, ``dt``, units and licence line."""
    d = info(name)
    rec = load_record(
        path(name), input_col=d.input_col, output_col=d.output_col, time_col=d.time_col, dt=d.dt
    )
    assert rec.z is not None  # every shipped record has an output column, read above
    return Dataset(x=rec.x, z=rec.z, dt=rec.dt, info=d)
