"""One browser tab's state, shared by its panels and its worker.

The state is the session document (without its data samples), the samples as arrays, and the
counters that tell the worker and the autosave loop what changed. Callbacks change it under
:attr:`TabState.lock` and then call :meth:`TabState.touch`, which wakes the worker.

viser runs every tab's callbacks on one shared pool of threads, so a button whose work takes
longer than a moment (a fit, the rate identification, an export, parsing an upload) is wired
with :meth:`TabState.job`: the click hands the work to a thread of the tab's own and returns at
once, and a click while that tab's job runs is ignored and said so in the status line. One tab's
flood of clicks then neither queues work nor delays the other tabs.
"""

from __future__ import annotations

import copy
import logging
import threading
import time
import traceback
from collections.abc import Callable

import numpy as np
import viser

import pihyst
from pihyst.files import modelfile

from .errors import SessionError
from .session import SessionStore
from .status import StatusLine, Toasts
from .view_types import Snapshot

log = logging.getLogger("app")


def split_arrays(doc: dict) -> tuple[dict, dict]:
    """The document without its data samples (nor its validation record), and the samples as
    arrays."""
    doc = copy.deepcopy({k: v for k, v in doc.items() if k != "validation"})
    d = doc.get("data")
    if not d:
        return doc, {}
    arrays = {"x": np.asarray(d["x"], dtype=float), "z": np.asarray(d["z"], dtype=float)}
    d["x"], d["z"] = [], []
    return doc, arrays


def validation_of(doc: dict):
    """The session's validation record as a ``pihyst.identification.Record`` (sampled at the
    data's dt, its skip by the automatic rule, as when it was uploaded), or None."""
    v, d = doc.get("validation"), doc.get("data")
    if not v or not d:
        return None
    from pihyst.identification import Record

    return Record(x=np.asarray(v["x"], dtype=float), z=np.asarray(v["z"], dtype=float),
                  dt=float(d["dt"]), name=v.get("name", "validation record"), skip="auto")


def tracking_of(doc: dict) -> dict | None:
    """The newest tracking experiment's table and traces in the session, if any."""
    for e in reversed(doc.get("experiments", [])):
        if e.get("traces"):
            return {"name": e["name"], "table": e["table"], "traces": e["traces"],
                    "selected": doc.get("tracking_signal"),
                    "protocol": doc.get("tracking_protocol", "steady")}
    return None


class TabState:
    """The session state of one browser tab and the callback helpers its panels share.

    Parameters
    ----------
    client : viser.ClientHandle
    store : SessionStore
    initial : dict
        A validated session document to start from.
    """

    def __init__(self, client: viser.ClientHandle, store: SessionStore, initial: dict):
        self.client = client
        self.store = store
        self.lock = threading.RLock()
        self.doc, self.arrays = split_arrays(initial)
        self.baseline = copy.deepcopy(initial)
        self.data_rev = 0
        #: The validation record (pihyst.identification.Record) or None; saved in the session
        #: as its ``validation`` entry (:meth:`current_doc`).
        self.validation = validation_of(initial)
        self.results_rev = 0
        self.version = 0
        self.saved_version = 0
        self.touched_at = time.monotonic()
        self.wake = threading.Event()
        self.closed = threading.Event()
        self.fitting = threading.Lock()
        self._job_lock = threading.Lock()
        #: The label of this tab's job running now (:meth:`job`), or None.
        self.running_job: str | None = None
        self.status = StatusLine(client.gui)
        self.toasts = Toasts(client)

    # -- reading -------------------------------------------------------------------------------
    def model(self):
        """The pihyst model of the current session (validated by ``pihyst.files.modelfile``)."""
        return modelfile.model_from_dict(self.doc["model"])

    def snapshot(self) -> Snapshot:
        """What the views read, taken under the lock."""
        with self.lock:
            d = self.doc
            data = None if not d.get("data") else {k: v for k, v in d["data"].items()
                                                   if k not in ("x", "z")}
            return Snapshot(
                model=self.model(), excitation=dict(d["excitation"]),
                actuator=dict(d["actuator"]), mapping_c=float(d["mapping_c"]), data=data,
                fit=copy.deepcopy(d.get("fit")), arrays=self.arrays,
                rate_fit=d.get("rate_fit"), tracking=tracking_of(d),
                live=d.get("live_tracking"), validation=self.validation,
            )

    def current_doc(self) -> dict:
        """The session as a document (data arrays included)."""
        with self.lock:
            doc = copy.deepcopy(self.doc)
            if doc.get("data"):
                doc["data"]["x"] = self.arrays["x"].tolist()
                doc["data"]["z"] = self.arrays["z"].tolist()
                v = self.validation
                if v is not None:
                    doc["validation"] = {"name": v.name, "x": v.x.tolist(), "z": v.z.tolist()}
        return doc

    def get(self, path):
        """The document's value at ``path`` (a tuple of keys and indices)."""
        node = self.doc
        for p in path:
            node = node[p]
        return node

    # -- changing ------------------------------------------------------------------------------
    def touch(self) -> None:
        """Record that the state changed and wake the worker."""
        with self.lock:
            self.version += 1
            self.touched_at = time.monotonic()
        self.wake.set()

    def set(self, path, value) -> None:
        """Set the document's value at ``path``; the caller holds the lock."""
        node = self.doc
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value

    def setter(self, path, handle) -> Callable:
        """A callback that copies the widget ``handle``'s value to ``path``."""
        def changed(_):
            v = handle.value
            if isinstance(v, float) and not np.isfinite(v):
                raise pihyst.PihystError(f"{path[-1]} must be a finite number; got {v}")
            with self.lock:
                self.set(path, v)
            self.touch()
        return changed

    def replace(self, doc: dict) -> None:
        """Make the validated session ``doc`` the state and its baseline; the caller holds the lock."""
        self.doc, self.arrays = split_arrays(doc)
        self.validation = validation_of(doc)
        self.baseline = copy.deepcopy(doc)
        self.data_rev += 1
        self.results_rev += 1

    def set_data(self, meta: dict, x: np.ndarray, z: np.ndarray) -> None:
        """Make ``x, z`` with ``meta`` the session's data; the last fit and the validation record
        (read with the columns of the data before) no longer apply."""
        with self.lock:
            self.doc["data"] = dict(meta, x=[], z=[])
            self.doc["fit"] = None
            self.validation = None
            self.arrays = {"x": np.asarray(x, dtype=float), "z": np.asarray(z, dtype=float)}
            self.data_rev += 1

    def clear_data(self) -> None:
        """Drop the session's data, its fit and the validation record."""
        with self.lock:
            self.doc["data"] = None
            self.doc["fit"] = None
            self.arrays = {}
            self.validation = None
            self.data_rev += 1

    def set_validation(self, record) -> None:
        """Make ``record`` (a ``pihyst.identification.Record``, or None) the validation record."""
        with self.lock:
            self.validation = record
            self.data_rev += 1

    # -- safety --------------------------------------------------------------------------------
    def toast(self, title: str, body: str, *, error: bool = False) -> None:
        """A notification in this tab that closes itself (:class:`app.status.Toasts`); the
        message also stays in the status line as the last one (``"message"``) until the next.

        ``title`` and ``body`` are plain text, shown as written wherever they appear: pass
        names, units and error messages as they are, never escaped (:mod:`app.status`)."""
        self.toasts.show(title, body, error=error)
        self.status.set("message", ("Error: " if error else "") + "**{title}** ({at}): {body}",
                        title=title, at=time.strftime("%H:%M:%S"), body=body)

    def notify(self, title: str, body: str, *, error: bool = False) -> None:
        """The same as :meth:`toast` (kept for the panels' calls)."""
        self.toast(title, body, error=error)

    def job(self, label: str, fn: Callable) -> Callable:
        """A callback that runs ``fn(event)`` (wrapped by :meth:`safe`) on a thread of this tab,
        off viser's callback pool that all tabs share; while one of this tab's jobs runs, a
        click is ignored and the status line names the job that runs."""
        run = self.safe(fn)

        def click(event=None):
            with self._job_lock:
                running = self.running_job
                if running is None:
                    self.running_job = label
            if running is not None:
                self.status.set("job", "**{running}** is still running: the click on **{label}** "
                                "was ignored; try again when it is done.", running=running,
                                label=label)
                return
            self.status.set("job", "**{label}** running...", label=label)
            threading.Thread(target=self._run_job, args=(run, event), daemon=True,
                             name=f"job-{self.client.client_id}").start()
        return click

    def _run_job(self, run: Callable, event) -> None:
        try:
            run(event)
        finally:
            with self._job_lock:
                self.running_job = None
            self.status.clear("job")

    def safe(self, fn: Callable) -> Callable:
        """Wrap a callback: errors become a notification; the app keeps running."""
        def run(event=None):
            try:
                fn(event)
            except (pihyst.PihystError, SessionError) as e:
                self.notify("Cannot do that", str(e), error=True)
            except Exception as e:  # a bug: report it in the tab and the log, keep serving
                log.error("callback failed:\n%s", traceback.format_exc())
                self.notify("Internal error", f"{type(e).__name__}: {e}", error=True)
        return run
