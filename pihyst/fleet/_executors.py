"""Where batch fits and sweeps run: any :class:`concurrent.futures.Executor`, a bounded queue.

pihyst has no scheduler of its own. :func:`local_executor` is the default, a standard
:class:`~concurrent.futures.ProcessPoolExecutor`; a Dask cluster's
``distributed.Client(...).get_executor()`` (or any other executor) is used the same way.
:func:`submit_bounded` keeps at most ``in_flight`` tasks submitted and yields each as it
finishes, so the inputs and results held at any time do not grow with the number of tasks.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from ..errors import PihystError

__all__ = [
    "ENV", "InlineExecutor", "WorkerReports", "compile_seconds", "compiled_in_task", "default_jobs",
    "local_executor", "start_fork_server", "submit_bounded", "task_result", "warm_spec",
]  # fmt: skip

#: What the fork server imports once, before it forks any worker: pihyst/fleet/_preload.py
#: imports the modules of a fit and an experiment and runs the task's kernels once.
_PRELOAD = ["pihyst.fleet._preload"]
#: The environment variable that names the fork server's warm-up task (JSON, :func:`warm_spec`);
#: set only for the start of the server, which reads it when it imports pihyst/fleet/_preload.py.
ENV = "PIHYST_FLEET_WARMUP"


def warm_spec(task: str, options: Any = None) -> str:
    """What the fork server warms up on before its first fork (the value of :data:`ENV`).

    Parameters
    ----------
    task : ``"fit"``, ``"sweep"`` or ``"sweep-file"``
        ``"fit"``: ``options`` is the batch's :class:`~pihyst.fleet.FitOptions`, or its two
        mappings ``(columns, fit)`` (the command line's, before it imports NumPy; None: the
        fit's defaults); ``"sweep"``: ``options`` is the document of the sweep's first point
        (None: a short run of the chapter's Table 1 experiment); ``"sweep-file"``: ``options`` is
        ``{"path": SPEC, "overrides": {...}}``, a sweep specification file that the server reads
        itself (the command line's, so that it starts the server before it imports pandas).

    Returns
    -------
    str
        JSON: ``{"task": ..., "options": ...}``.
    """
    if task == "fit" and options is None:
        body = None
    elif task == "fit":
        columns, fit = options if isinstance(options, tuple) else (options.columns, options.fit)
        body = {"columns": dict(columns), "fit": dict(fit)}
    elif task in ("sweep", "sweep-file"):
        body = options
    else:
        raise PihystError(f"unknown warm-up task {task!r}: 'fit', 'sweep' or 'sweep-file'")
    return json.dumps({"task": task, "options": body}, allow_nan=False, default=str)


def compile_seconds() -> float:
    """Seconds this process spent compiling pihyst's kernels so far (pihyst/_jit.py; 0 while
    numba's cache is warm, and before any kernel module is imported). In a worker of the default
    pool they include the fork server's, inherited with its memory."""
    jit = sys.modules.get("pihyst._jit")
    return 0.0 if jit is None else float(jit.compiled().seconds)


def compiled_in_task(fn: Callable[..., Any], *args: Any) -> tuple[Any, list]:
    """``fn(*args)`` and what the worker reports about its kernels: ``[fork server's seconds,
    this call's seconds, warm-up error]``. The first is what the warm fork server spent
    compiling before this worker was forked (pihyst/fleet/_preload.py; 0 outside it), the second
    what this call spent; both are 0 while numba's cache is warm. The third is why the server's
    warm-up failed (None when it worked, or outside a fork server). :class:`WorkerReports`
    gathers them for the caller."""
    preload = sys.modules.get("pihyst.fleet._preload")
    before = compile_seconds()
    out = fn(*args)
    return out, [float(getattr(preload, "COMPILED_S", 0.0)), compile_seconds() - before,
                 getattr(preload, "WARM_ERROR", None)]


class WorkerReports:
    """What the tasks of a batch or sweep said about their kernels (:func:`compiled_in_task`).

    Attributes
    ----------
    compiled_s : float
        Seconds spent compiling kernels: the fork server's once, plus every task's. 0 while
        numba's cache is warm; more means it was cold.
    warm_error : str or None
        Why the fork server's warm-up failed (the workers then loaded their kernels themselves).
    """

    def __init__(self) -> None:
        self._server_s = 0.0
        self._tasks_s = 0.0
        self.warm_error: str | None = None

    def add(self, report: list | None) -> None:
        """Take one task's report (None: a task that failed before it could report)."""
        if not report:
            return
        server_s, task_s, warm_error = report
        self._server_s = max(self._server_s, float(server_s))
        self._tasks_s += float(task_s)
        self.warm_error = self.warm_error or warm_error

    @property
    def compiled_s(self) -> float:
        return self._server_s + self._tasks_s


class InlineExecutor(cf.Executor):
    """Runs each task in the caller's thread when it is submitted: serial, for debugging and
    for comparing with a pool (the results must be the same).

    Examples
    --------
    >>> InlineExecutor().submit(pow, 2, 10).result()
    1024
    """

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` now; the returned future holds its result or exception."""
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as e:  # kept in the future, as a pool would
            future.set_exception(e)
        return future


def default_jobs() -> int:
    """The machine's cores available to this process (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def local_executor(jobs: int | None = None, warm: str | None = None) -> cf.ProcessPoolExecutor:
    """A process pool of ``jobs`` workers (default :func:`default_jobs`).

    The workers start from a fork server (not a fork of the caller, which may run threads, such
    as a progress bar's) that has imported the modules of a fit and an experiment and loaded a
    fit's compiled kernels once (pihyst/fleet/_preload.py), so a worker's first task costs what
    its later ones cost. The fork server is started here, so its warm-up (about a second) runs
    on another core while the caller reads the records; it serves every later pool of the
    calling process; ``warm`` (:func:`warm_spec`) names the task it warms up on, when this call
    starts it.
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise PihystError(f"`jobs` must be a whole number of processes >= 1; got {jobs!r}")
    ctx = start_fork_server(warm) or multiprocessing.get_context("spawn")  # spawn: no fork server here
    return cf.ProcessPoolExecutor(max_workers=jobs or default_jobs(), mp_context=ctx)


def start_fork_server(warm: str | None = None) -> multiprocessing.context.BaseContext | None:
    """Start the warm fork server of :func:`local_executor` now (idempotent; returns at once) and
    return its context, or ``None`` on a platform without one. The command line calls it first
    thing for ``--batch`` and ``--sweep``, so the server's warm-up overlaps the command's own
    imports and record reading instead of following them.

    ``warm`` (:func:`warm_spec`) is the task the server runs once before its first fork, with the
    options of the real tasks (None: the fit's defaults); it is passed in the server's environment
    (:data:`ENV`, set only while the server starts: a value in the caller's environment is never
    read), and ignored when the server is running already.
    """
    try:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        from multiprocessing import forkserver

        before = os.environ.get(ENV)
        if warm is None:  # the fit's defaults: never a value the user's environment happens to hold
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = warm
        try:
            forkserver.ensure_running()  # returns at once: the server warms up while the caller goes on
        finally:
            if before is None:
                os.environ.pop(ENV, None)
            else:
                os.environ[ENV] = before
    except ValueError:
        return None
    return ctx


def submit_bounded(
    executor: cf.Executor, tasks: Iterable[tuple[Any, tuple]], *, in_flight: int,
) -> Iterator[tuple[Any, cf.Future]]:
    """Submit ``(key, (fn, *args))`` tasks with at most ``in_flight`` pending; yield
    ``(key, future)`` as each finishes (in the order they finish)."""
    pending: dict[cf.Future, Any] = {}
    it = iter(tasks)
    exhausted = False
    in_flight = max(1, int(in_flight))
    while True:
        while not exhausted and len(pending) < in_flight:
            try:
                key, (fn, *args) = next(it)
            except StopIteration:
                exhausted = True
                break
            try:
                pending[executor.submit(fn, *args)] = key
            except cf.BrokenExecutor:
                raise PihystError(
                    "the worker processes stopped (killed, or out of memory): what finished is kept; "
                    "run the same command again to go on, with fewer --jobs if memory is short"
                ) from None
        if not pending:
            return
        finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for f in finished:
            yield pending.pop(f), f


def task_result(future: cf.Future, on_error: Callable[[BaseException], Any] | None = None) -> Any:
    """The task's result; a task that raised (a worker that died, a bug) becomes the row
    ``{"status": "error", "error": ...}`` (or what ``on_error(exception)`` returns) so the other
    tasks go on."""
    try:
        return future.result()
    except Exception as e:  # the worker's exception, re-raised here: reported in its row
        if on_error is not None:
            return on_error(e)
        msg = " ".join(str(e).split())[:300]
        return {"status": "error", "error": f"the worker failed: {type(e).__name__}: {msg}"}
