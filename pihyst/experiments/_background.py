"""Experiments off the caller's thread: progress, partial results, cancellation, errors.

This is the API the workbench uses::

    handle = start("table1", out_dir="results/table1")
    handle.progress          # 0.0 .. 1.0
    handle.partial()         # table of the conditions finished so far
    handle.cancel()          # stops within a fraction of a second
    handle.result()          # ExperimentResult (re-raises the run's error)
    handle.error             # the exception that ended the run, or None

Cancellation is cooperative: the run checks a flag between steps, and every step (one
identification record or one 5 s simulated run) takes a fraction of a second. A cancelled or
failed run saves nothing; a complete result goes to a new folder and never replaces one
(:meth:`ExperimentResult.save`).

Examples
--------
>>> from pihyst.experiments import start
>>> from pihyst.experiments import get_experiment, Sine
>>> spec = get_experiment("table1").replace(
...     signals=(Sine(10.0),), controllers=("no-model",), protocols=("steady",), repeats=2)
>>> handle = start(spec)
>>> result = handle.result(timeout=60)
>>> handle.status, handle.progress
('done', 1.0)
"""

from __future__ import annotations

import threading
from pathlib import Path

import pandas as pd

from ..errors import ExperimentCancelled, ExperimentError
from ._chapter import get_experiment, run_experiment
from ._runner import ExperimentResult, aggregate, condition_columns
from ._spec import ExperimentSpec

__all__ = ["RunHandle", "start"]


class RunHandle:
    """A background experiment run (made by :func:`start`); the run starts when it is made.

    Attributes
    ----------
    spec : ExperimentSpec
    out_dir : Path or None
        Where the complete result is saved when the run finishes.
    """

    def __init__(self, spec: ExperimentSpec, out_dir: Path | None):
        self.spec = spec
        self.out_dir = out_dir
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._done = 0
        self._total = 1
        self._rows: list[dict] = []
        self._result: ExperimentResult | None = None
        self._error: BaseException | None = None
        self._saved: Path | None = None
        self._thread = threading.Thread(target=self._work, name=f"pihyst-{spec.name}", daemon=True)
        self._thread.start()

    def _progress(self, done: int, total: int) -> None:
        with self._lock:
            self._done, self._total = done, total

    def _row(self, row: dict) -> None:
        with self._lock:
            self._rows.append(row)

    def _work(self) -> None:
        try:
            result = run_experiment(
                self.spec, on_progress=self._progress, on_row=self._row, should_stop=self._stop.is_set
            )
            if self.out_dir is not None:
                self._saved = result.save(self.out_dir)
            self._result = result
        except BaseException as e:  # reported through .error and .result(), never swallowed
            self._error = e
        finally:
            self._finished.set()

    @property
    def progress(self) -> float:
        """Fraction of the steps done, 0 to 1."""
        with self._lock:
            return 1.0 if self._result is not None else self._done / max(self._total, 1)

    @property
    def status(self) -> str:
        """``"running"``, ``"done"``, ``"cancelled"`` or ``"failed"``."""
        if not self._finished.is_set():
            return "running"
        if self._error is None:
            return "done"
        return "cancelled" if isinstance(self._error, ExperimentCancelled) else "failed"

    @property
    def done(self) -> bool:
        """Whether the run has ended (in any way)."""
        return self._finished.is_set()

    @property
    def error(self) -> BaseException | None:
        """The exception that ended the run (``ExperimentCancelled`` after a cancel)."""
        return self._error

    @property
    def saved_to(self) -> Path | None:
        """The folder the result was saved in, once it has been."""
        return self._saved

    def partial(self) -> pd.DataFrame:
        """Table (mean and std over the repeats so far) of the runs finished so far."""
        with self._lock:
            rows = list(self._rows)
        if self.spec.kind != "tracking":
            return self._result.table if self._result is not None else pd.DataFrame()
        return aggregate(pd.DataFrame(rows), condition_columns(self.spec))

    def cancel(self) -> None:
        """Ask the run to stop; it does so at its next check (a fraction of a second)."""
        self._stop.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the run ends or ``timeout`` s pass; returns whether it ended."""
        return self._finished.wait(timeout)

    def result(self, timeout: float | None = None) -> ExperimentResult:
        """The finished result; re-raises the run's error (or a cancellation)."""
        if not self._finished.wait(timeout):
            raise TimeoutError(f"experiment {self.spec.name!r} still running after {timeout} s")
        if self._error is not None:
            raise self._error
        assert self._result is not None  # finished without an error: the run set its result
        return self._result


def start(spec: ExperimentSpec | str, *, out_dir: str | Path | None = None) -> RunHandle:
    """Start an experiment on a background thread.

    Parameters
    ----------
    spec : ExperimentSpec or str
        A specification, or the name of a registered experiment.
    out_dir : path, optional
        Folder to save the complete result in when the run ends well: created if new, else a new
        subfolder of it (nothing there is replaced).

    Returns
    -------
    RunHandle
    """
    if isinstance(spec, str):
        spec = get_experiment(spec)
    if not isinstance(spec, ExperimentSpec):
        raise ExperimentError(f"`spec` must be an ExperimentSpec or a name; got {spec!r}")
    return RunHandle(spec, None if out_dir is None else Path(out_dir))
