"""Batch fits: one model file per record and one summary table, on any executor, resumable.

:func:`fit_batch` fits every record of a list with the same options (those of ``pihyst fit``)
and writes, into one output folder:

``<record>.json``
    the model file of each record that could be fitted (the same text ``pihyst fit -o`` writes);
``batch.jsonl``
    the journal: one JSON line per finished record, appended (and synced) as soon as it
    finishes, in the order records finish. It holds the record's content digest and the hash
    of the options, which is what makes a batch resumable: a record whose digest and options
    match a journal line is not fitted again, so a batch that was killed resumes where it
    stopped and a finished one is a no-op;
``summary.csv``, ``summary.json``
    the table, one row per record of this call in the order given, written from the journal
    when the batch ends.

The work of one record (:func:`fit_one`) is a pure function of the record's bytes and the
options: it runs in whatever :class:`concurrent.futures.Executor` is passed (a local process
pool by default; a Dask ``distributed.Client(...).get_executor()`` runs the same call), and the
results are bit for bit the same in every one (:func:`pihyst.fit` runs its least squares on
one BLAS thread). The records are read by the calling
process and sent to the workers as bytes, so workers need no shared file system; at most
``2 * jobs`` records are in flight at a time, so memory does not grow with the batch.

A record that cannot be read or fitted gets a row with ``status = "error"`` and the one-line
reason; the others go on.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import math
import os
import re
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import DataError, PihystError
from ..files._outputs import OutputError, check_result_folder, folder_mode, write_output
from ..files._safe_read import parse_json, read_bytes
from ..files._tables import MAX_BYTES
from ._executors import (
    WorkerReports,
    compiled_in_task,
    local_executor,
    submit_bounded,
    task_result,
    warm_spec,
)

__all__ = [
    "JOURNAL",
    "SUMMARY_COLUMNS",
    "BatchResult",
    "FitOptions",
    "fit_batch",
    "fit_one",
    "read_journal",
]

#: The batch's journal in the output folder: one JSON row per record as it finishes (a batch
#: run again skips the records whose bytes and options match a row).
JOURNAL = "batch.jsonl"
#: The flat columns of ``summary.csv`` (``summary.json`` has the same rows, plus per-record
#: validation scores under ``validation``).
SUMMARY_COLUMNS = (
    "record", "path", "status", "model_file", "samples", "dt", "train_rmse", "train_rmse_pct",
    "train_max_error_pct", "holdout_rmse_pct", "validation_records", "validation_rmse_pct_mean",
    "validation_rmse_pct_max", "validation_max_error_pct_max", "delay_s", "delay_uncertainty_s",
    "skip_samples", "creep_tau_s", "creep_w", "well_conditioned", "warnings", "error", "time_s",
    "options_hash", "digest",
)  # fmt: skip

_FIT_KEYS = (
    "n_play", "n_deadzone", "mode", "spacing", "delay", "lag", "max_lag", "max_delay", "creep",
    "period", "skip", "train_fraction", "train_seconds", "refine", "input_unit", "output_unit",
    "validation_tare",
)  # fmt: skip
_COLUMN_KEYS = ("input_col", "output_col", "time_col", "dt")


@dataclass(frozen=True)
class FitOptions:
    """The options of every fit of a batch: the columns to read and :func:`pihyst.fit`'s options.

    ``columns`` holds ``input_col``, ``output_col``, ``time_col`` and ``dt`` as ``pihyst fit``
    takes them (one of ``time_col`` and ``dt`` is needed); ``fit`` holds the fit's options
    with the command line's units: ``skip`` and ``train_seconds`` in seconds (converted to
    samples with each record's own sample period), ``creep`` ``None``, ``"auto"`` or a list of
    time constants.

    Examples
    --------
    >>> o = FitOptions({"input_col": 1, "output_col": 5, "dt": 0.005}, {"n_play": 8})
    >>> len(o.hash)
    16
    >>> o.hash == FitOptions({"dt": 0.005, "output_col": 5, "input_col": 1}, {"n_play": 8}).hash
    True
    """

    columns: Mapping[str, Any]
    fit: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for what, given, known in (("columns", self.columns, _COLUMN_KEYS), ("fit", self.fit, _FIT_KEYS)):
            unknown = sorted(set(given) - set(known))
            if unknown:
                raise PihystError(f"unknown batch {what} option(s) {unknown}; known: {list(known)}")
        if self.columns.get("input_col") is None or self.columns.get("output_col") is None:
            raise PihystError("a batch fit needs `input_col` and `output_col` (--input-col, --output-col)")
        if self.columns.get("dt") is None and self.columns.get("time_col") is None:
            raise PihystError("the sample period is unknown: give --dt SECONDS or --time-col COLUMN")
        object.__setattr__(self, "columns", dict(self.columns))
        object.__setattr__(self, "fit", dict(self.fit))
        try:
            self.to_json()
        except (TypeError, ValueError):
            raise PihystError("batch options must be plain numbers, strings, lists and None") from None

    def to_json(self) -> str:
        """The options as canonical JSON (sorted keys): what :attr:`hash` digests."""
        return json.dumps({"columns": self.columns, "fit": self.fit}, sort_keys=True, allow_nan=False)

    @property
    def hash(self) -> str:
        """A short digest of the options and the pihyst version that fits with them: a journal
        line with another hash was fitted differently, and its record is fitted again."""
        return hashlib.sha256(f"{__version__}\n{self.to_json()}".encode()).hexdigest()[:16]


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())[:300] or type(e).__name__


def _score_validation(model, rec, skip_rule, tare_window=None, name: str = "") -> dict:
    """The fitted ``model`` on another record (cross-record score), exactly as ``pihyst fit
    --validate`` and ``pihyst apply`` score it (:func:`pihyst.identification.score`): from the
    record's skip (the fit's bounded rule for ``"auto"``) and the model's own delay on; with
    ``tare_window`` ``(t0, t1)`` s, re-zeroed on it first and scored from ``t1`` on."""
    from ..identification import Record, score

    if not math.isclose(rec.dt, model.dt, rel_tol=1e-9):
        raise DataError(f"its sample period {rec.dt:g} s differs from the fitted record's {model.dt:g} s")
    skip = "auto" if skip_rule == "auto" else round(skip_rule / rec.dt)
    s = score(model, Record.from_table(rec, name=name, skip=skip),
              tare_window=None if tare_window is None else tuple(tare_window))
    out = {"rmse": s.rmse, "rmse_pct": s.rmse_pct, "max_error_pct": s.max_error_pct}
    if s.tare is not None:
        out.update(tare_gain=s.tare["gain"], tare_offset=s.tare["offset"])
    return out


def fit_one(
    name: str, data: bytes, options: FitOptions, validation: Sequence[tuple[str, bytes]] = (),
) -> dict:
    """Fit one record given as bytes; returns its summary row, with the model file text under
    ``"model_text"`` (absent when the fit failed).

    A pure function of its arguments (it runs in worker processes): every error it can meet
    becomes ``status = "error"`` with a one-line ``error``; warnings raised during the fit are
    kept in ``warnings``. ``validation`` records (name, bytes) are read with the same columns
    and scored with the fitted model (``validation`` of the row; a record that cannot be read
    or scored is named in ``warnings``).
    """
    from ..files._tables import load_record
    from ..files.modelfile import dumps
    from ..identification import fit

    started = time.perf_counter()
    row: dict[str, Any] = {"record": name, "status": "error", "digest": _digest(data)}
    caught: list[str] = []
    o = options.fit
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            rec = load_record(data, name=name, **options.columns)
            row.update(samples=int(rec.x.size), dt=rec.dt)
            skip = o.get("skip", "auto")
            train_seconds = o.get("train_seconds")
            kwargs = {k: v for k, v in o.items() if k not in ("skip", "train_seconds", "validation_tare")}
            res = fit(
                rec.x, rec.z, dt=rec.dt, skip="auto" if skip == "auto" else round(skip / rec.dt),
                train_samples=None if train_seconds is None else round(train_seconds / rec.dt),
                **kwargs,
            )
            text = dumps(res.model)
            scores = []
            for vname, vdata in validation:
                if _digest(vdata) == row["digest"]:
                    continue  # the record itself: its score is the in-record one
                try:
                    vrec = load_record(vdata, name=vname, **options.columns)
                    scores.append({"record": vname, **_score_validation(
                        res.model, vrec, skip, o.get("validation_tare"), vname)})
                except PihystError as e:
                    caught.append(f"validation record {vname}: {_one_line(e)}")
        caught += [str(w.message) for w in seen if _for_users(w.category)]
    except PihystError as e:
        row.update(error=_one_line(e), time_s=time.perf_counter() - started)
        row["warnings"] = "; ".join(caught)
        return row
    except (MemoryError, ArithmeticError, ValueError, TypeError, IndexError, RuntimeError) as e:
        # The least squares or a numerical stage failed on this record: its row says so and the
        # batch goes on (the single `pihyst fit` reports these as one line too).
        row.update(error=f"{type(e).__name__}: {_one_line(e)}", time_s=time.perf_counter() - started)
        row["warnings"] = "; ".join(caught)
        return row
    s = res.summary()
    if not s["well_conditioned"]:
        caught.append("the model is ill-conditioned: its eq. 13 inverse is not exact")
    pct = [v["rmse_pct"] for v in scores]
    row.update(
        status="ok", train_rmse=s["train_rmse"], train_rmse_pct=s["train_rmse_pct"],
        train_max_error_pct=s["train_max_error_pct"], holdout_rmse_pct=s["holdout_rmse_pct"],
        validation_records=len(scores),
        validation_rmse_pct_mean=sum(pct) / len(pct) if pct else None,
        validation_rmse_pct_max=max(pct) if pct else None,
        validation_max_error_pct_max=max(v["max_error_pct"] for v in scores) if scores else None,
        validation=scores, delay_s=s["delay"], delay_uncertainty_s=s["delay_uncertainty"],
        skip_samples=s["skip_samples"], creep_tau_s=s["creep_tau"], creep_w=s["creep_w"],
        well_conditioned=s["well_conditioned"], warnings="; ".join(caught), error="",
        time_s=time.perf_counter() - started, model_text=text,
    )
    return row


def _fit_task(name: str, data: bytes, options: FitOptions, validation: Sequence[tuple[str, bytes]]) -> dict:
    """:func:`fit_one` as a batch submits it: its row, with the worker's report on its kernels
    (:func:`~pihyst.fleet._executors.compiled_in_task`) under ``"_worker"``, which the batch
    takes out of the row before it journals it."""
    row, report = compiled_in_task(fit_one, name, data, options, validation)
    row["_worker"] = report
    return row


def _for_users(category: type[Warning]) -> bool:
    # NumPy's floating-point RuntimeWarnings are about intermediate numbers the fit checks
    # itself (as the command line, which does not show them either).
    return not (issubclass(category, RuntimeWarning) and not category.__module__.startswith("pihyst"))


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class BatchResult:
    """What :func:`fit_batch` returns.

    Attributes
    ----------
    out_dir : Path
    rows : list of dict
        One per record of the call, in the order given (the rows of ``summary.json``).
    fitted, skipped, failed : int
        Records fitted now (a model file written), skipped as already in the journal with the
        same options and bytes, and whose row is an error (now or before).
    compiled_s : float
        Seconds the workers (and the fork server before them) spent compiling kernels: 0 while
        numba's cache is warm; more means it was cold (the command line says so).
    warm_error : str or None
        Why the fork server's warm-up failed, if it did (the command line says so).
    """

    out_dir: Path
    rows: list[dict]
    fitted: int
    skipped: int
    failed: int
    compiled_s: float = 0.0
    warm_error: str | None = None


def read_journal(out_dir: str | os.PathLike) -> dict[str, dict]:
    """The journal's rows by record path (the last line of each record wins).

    A line cut short by a killed batch (the last one) is ignored: that record is fitted again.
    """
    path = Path(out_dir) / JOURNAL
    rows: dict[str, dict] = {}
    if not path.exists():
        return rows
    text = read_bytes(path, what=f"batch journal {path}", max_bytes=1 << 30).decode("utf-8", "replace")
    for line in text.splitlines():
        try:  # bounded depth and size: a planted or damaged line is skipped, never a RecursionError
            row = parse_json(line, what="a batch journal line")
        except PihystError:
            continue
        if isinstance(row, dict) and isinstance(row.get("path"), str):
            rows[row["path"]] = row
    return rows


def _prepare_folder(out_dir: Path) -> None:
    """A new folder, an empty one, or a batch folder (one with a journal): never another's files."""
    check_result_folder(out_dir)
    if not out_dir.exists():
        out_dir.mkdir(parents=True, mode=folder_mode())
        return
    if not (out_dir / JOURNAL).is_file() and any(out_dir.iterdir()):
        raise OutputError(
            f"`-o` must be a new folder, an empty one or an earlier batch's (with {JOURNAL}); "
            f"{out_dir} holds other files: give another folder"
        )


def _model_names(paths: Sequence[Path]) -> list[str]:
    """A model file name per record: its stem, with a digest of its path when stems repeat."""
    stems = [re.sub(r"[^\w.-]", "_", p.stem) or "record" for p in paths]
    names = []
    for p, stem in zip(paths, stems, strict=True):
        if stems.count(stem) > 1 or stem in (Path(JOURNAL).stem, "summary"):
            stem = f"{stem}-{hashlib.sha256(str(p).encode()).hexdigest()[:8]}"
        names.append(f"{stem}.json")
    return names


def _finished(row: dict | None, digest: str, options_hash: str, out_dir: Path) -> bool:
    if row is None or row.get("digest") != digest or row.get("options_hash") != options_hash:
        return False
    if row.get("status") == "ok":
        return (out_dir / row.get("model_file", "")).is_file()
    return row.get("stage") != "output"  # a record that cannot be fitted fails again; a model
    # file that could not be written (it existed, the disk was full) is tried again


def _save_model(row: dict, out_dir: Path, name: str, force: bool) -> None:
    """Write the row's model file; an existing file with the same text is kept as it is."""
    text = row.pop("model_text", None)
    if text is None:
        return
    target = out_dir / name
    if target.is_file() and not target.is_symlink() and target.read_bytes() == text.encode():
        row["model_file"] = name  # a batch killed between this file and its journal line
        return
    try:
        write_output(target, text, force=force)
    except OutputError as e:
        row.update(status="error", error=_one_line(e), stage="output")
        return
    row["model_file"] = name


def _append(journal, row: dict) -> None:
    journal.write(json.dumps(row, allow_nan=False, default=str) + "\n")
    journal.flush()
    os.fsync(journal.fileno())


def _write_summary(out_dir: Path, rows: list[dict]) -> None:
    """``summary.csv`` and ``summary.json`` from the rows (with the csv module: the command that
    runs the batch never imports pandas, which would cost it a second after the last fit)."""
    import csv
    import io

    from ._sweep_out import csv_cell

    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for r in rows:
        cells = {k: csv_cell(r.get(k)) for k in SUMMARY_COLUMNS}  # text escaped: never formulas
        for k in ("creep_tau_s", "creep_w"):  # numbers, written as they are
            if isinstance(r.get(k), list):
                cells[k] = " ".join(f"{v:.17g}" for v in r[k])
        w.writerow(cells.values())
    write_output(out_dir / "summary.csv", text.getvalue(), force=True)
    write_output(out_dir / "summary.json", json.dumps(rows, indent=1, allow_nan=False, default=str) + "\n",
                 force=True)


def fit_batch(
    records: Iterable[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    options: FitOptions,
    validation: Iterable[str | os.PathLike] = (),
    executor: cf.Executor | None = None,
    jobs: int | None = None,
    force: bool = False,
    progress: Callable[[float, str], None] | None = None,
) -> BatchResult:
    """Fit every record with the same options into ``out_dir``; see the module docstring.

    Parameters
    ----------
    records : paths of the measured records (tables ``pihyst fit`` reads).
    out_dir : the output folder: new (created), empty, or an earlier batch's (resumed).
    options : the columns and fit options, the same for every record.
    validation : records every model is also scored on (cross-record scores; a record that is
        also fitted is left out of its own validation).
    executor : where the fits run; by default a local process pool of ``jobs`` processes
        (default: the machine's cores), shut down at the end. A given executor is left running.
    jobs : worker processes of the default executor; also how many records are in flight
        (twice this) with a given one (default: its ``_max_workers`` or the cores).
    force : replace a model file from a fit with other options (without it, that record's
        row is an error naming the file).
    progress : ``progress(fraction, stage)`` after every record.

    Returns
    -------
    BatchResult

    Raises
    ------
    OutputError
        ``out_dir`` is a file, or a folder with files of something other than a batch.
    PihystError
        No records, or a validation record that cannot be read.
    """
    paths = [Path(p) for p in records]
    if not paths:
        raise PihystError("name at least one record to fit")
    if len({os.path.abspath(p) for p in paths}) != len(paths):
        raise PihystError("a record is named twice: name each once")
    out = Path(out_dir)
    _prepare_folder(out)
    own = executor is None
    # The default pool first: its fork server warms up on another core while this process
    # reads and hashes the records (pihyst/fleet/_preload.py).
    pool: cf.Executor = local_executor(jobs, warm_spec("fit", options)) if executor is None else executor
    try:
        return _run_batch(paths, out, options, validation, pool, jobs, force, progress)
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def _run_batch(paths, out, options, validation, pool, jobs, force, progress) -> BatchResult:
    """:func:`fit_batch` once its folder is checked and its executor is running."""
    vdata = [(Path(v).name, read_bytes(v, what=f"validation record {v}", max_bytes=MAX_BYTES,
                                       error=DataError)) for v in validation]
    journal_rows = read_journal(out)
    names = _model_names([Path(os.path.abspath(p)) for p in paths])
    done: dict[int, dict] = {}
    todo = []
    fitted = skipped = 0
    workers = WorkerReports()  # kernels compiled in the workers, a failed warm-up
    for i, p in enumerate(paths):
        key = os.path.abspath(p)
        base = {"record": p.name, "path": key, "options_hash": options.hash}
        try:
            data = read_bytes(p, what=f"record {p}", max_bytes=MAX_BYTES, error=DataError)
        except PihystError as e:
            done[i] = {**base, "status": "error", "error": _one_line(e), "digest": None}
            continue
        digest = _digest(data)
        if _finished(journal_rows.get(key), digest, options.hash, out):
            done[i] = journal_rows[key]
            skipped += 1
            continue
        todo.append((i, p, base, len(data)))
        del data  # read again when submitted: at most the in-flight records are in memory
    # The longest records first (a fit's time grows with its samples): the last tasks are then
    # the short ones, and no worker is left alone with a long fit at the end.
    todo.sort(key=lambda t: -t[3])
    total = len(paths)
    with open(out / JOURNAL, "a", encoding="utf-8") as journal:
        if journal.tell() and not (out / JOURNAL).read_bytes().endswith(b"\n"):
            journal.write("\n")  # a line cut short by a kill stays alone on its line
        for i in done:
            if done[i].get("digest") is None:  # unreadable now: journalled, fitted on resume
                _append(journal, done[i])

        def tasks():
            for i, p, base, _ in todo:
                try:
                    data = read_bytes(p, what=f"record {p}", max_bytes=MAX_BYTES, error=DataError)
                except PihystError as e:
                    done[i] = {**base, "status": "error", "error": _one_line(e), "digest": None}
                    _append(journal, done[i])
                    continue
                yield (i, base), (_fit_task, p.name, data, options, vdata)

        for (i, base), future in submit_bounded(pool, tasks(), in_flight=2 * (jobs or _workers(pool))):
            row = {**base, **task_result(future)}
            workers.add(row.pop("_worker", None))
            _save_model(row, out, names[i], force)
            _append(journal, row)
            done[i] = row
            fitted += row.get("status") == "ok"
            if progress is not None:
                progress(len(done) / total, f"{len(done)}/{total} records")
    rows = [done[i] for i in range(total)]
    _write_summary(out, rows)
    if progress is not None:
        progress(1.0, "done")
    failed = sum(r.get("status") != "ok" for r in rows)
    return BatchResult(out, rows, fitted, skipped, failed, compiled_s=workers.compiled_s,
                       warm_error=workers.warm_error)


def _workers(pool: cf.Executor) -> int:
    return int(getattr(pool, "_max_workers", 0) or os.cpu_count() or 1)
