"""``pihyst fit A B C --rate``: the rate-dependent model from records at several rates (eq. 17-19).

Each file is read with the same columns and sample period options as ``pihyst fit``; the
identification is :func:`pihyst.rate.fit_rate` without a base model (structure, delay, skip and
creep as for ``pihyst fit``, on the slowest record; then the joint fits and the per-record and
leave-one-rate-out errors of the rate-independent model, the rate-dependent model and hysteresis
plus an output lag (``--output-lag none`` leaves that out); the model written is the one with the
lowest mean leave-one-rate-out error).
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass

import numpy as np

from ..errors import PihystError
from ..files._outputs import check_output
from ._report import write_and_report

__all__ = ["cmd_fit_rate"]


@dataclass(frozen=True)
class _FileRecord:
    """A record read from one file, in the shape of ``pihyst.identification.Record``."""

    x: np.ndarray
    z: np.ndarray
    dt: float
    name: str
    skip: int | str


def _records(args, read_record) -> list[_FileRecord]:
    if args.dataset is not None:
        raise PihystError("--rate reads records from files (pihyst fit A B C --rate); "
                          "--dataset is one record")
    files = list(args.data or ())
    if len(files) < 2:
        raise PihystError("--rate needs records at 2 or more rates: name 2 or more data files")
    out = []
    for path in files:
        one = copy.copy(args)
        one.data = path
        rec = read_record(one, need_output=True)
        args.input_unit, args.output_unit = one.input_unit, one.output_unit
        skip = "auto" if args.skip == "auto" else round(args.skip / rec.dt)
        out.append(_FileRecord(x=rec.x, z=rec.z, dt=rec.dt, name=os.path.basename(str(path)), skip=skip))
    return out


def cmd_fit_rate(args, read_record, bar) -> int:
    """Run ``pihyst fit ... --rate``; options of ``fit`` that a rate fit has no use for are refused.

    ``read_record(args, need_output=True)`` reads the record ``args.data`` names, ``bar(args,
    text)`` gives the progress callback's context: the ``fit`` command's own.
    """
    from ..rate import fit_rate

    if not args.rate:
        raise PihystError("several data files are fitted together with --rate (the rate-dependent model)")
    for option, unused in (("--train-seconds", args.train_seconds is not None),
                           ("--train-fraction", args.train_fraction != 1.0), ("--no-refine", args.no_refine),
                           ("--spacing", args.spacing != "uniform"), ("--period", args.period is not None),
                           ("--max-lag", args.max_lag is not None)):
        if unused:
            raise PihystError(f"{option} does not apply to --rate (the rate fit uses every sample "
                              "after the skip)")
    inputs = tuple(args.data or ())
    if args.output:
        check_output(args.output, inputs=inputs, force=args.force)
    records = _records(args, read_record)
    creep = None if args.no_creep else (args.creep_tau or "auto")
    with bar(args, "fit --rate") as progress:
        res = fit_rate(
            records, delay=args.delay, lag=args.lag if isinstance(args.lag, int) else 0,
            max_delay=args.max_delay, positive=args.mode == "invertible", n_play=args.n_play,
            n_deadzone=args.n_deadzone, creep=creep, input_unit=args.input_unit,
            output_unit=args.output_unit, output_lag=args.output_lag or "auto", progress=progress,
        )
    return write_and_report(args, res, inputs)
