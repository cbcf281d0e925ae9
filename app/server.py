"""The viser server of the workbench: one :class:`~app.workbench.Workbench` per browser tab.

Only the workbench's own page connects (:mod:`app.origin`: Origin, Host and, beyond loopback, a
token), uploads are bounded by the server's own record (:mod:`app.upload_guard`), and a malformed
client message is dropped without closing its connection (:mod:`app.wire`).

Page open is made short in three ways: at start a background thread computes the views of the
session every tab opens once (:func:`warm`), which loads the compiled kernels from numba's cache
and the views' imports before any tab waits for them; a new tab is sent Plotly's script (about
4.8 MB, plotly.js 4.1.1) before its panels are built (:func:`send_plotly_js`), so the browser
reads it while the server builds the tab, instead of after; and the tab builds its plot panel and
starts the worker that draws the view on show before the control panels
(:class:`~app.workbench.Workbench`), so the first figure does not wait for every widget's message.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from pathlib import Path

import viser
from viser import _messages as viser_messages

import pihyst
import pihyst.files.modelfile

from . import markup, origin, resources, upload_guard, wire
from .session import SessionStore
from .session import read as session_read
from .workbench import Workbench

log = logging.getLogger("app")

EXAMPLES = resources.examples_dir()
upload_guard.install()  # before any client's GUI exists: viser binds its handlers then
origin.install()  # before viser builds its websockets server
wire.install()
LOOPBACK = origin.LOOPBACK_HOSTS


def warm(doc: dict) -> None:
    """Compute the views of the session ``doc`` once and throw them away (run at server start,
    on a thread of its own): the first tab then finds numba's kernels loaded from its cache and
    the views' modules imported. A view the session does not allow is skipped."""
    from . import transport, views
    from .state import split_arrays
    from .view_types import Snapshot

    t0 = time.perf_counter()
    try:
        d, arrays = split_arrays(doc)
        data = None if not d.get("data") else {k: v for k, v in d["data"].items() if k not in ("x", "z")}
        snap = Snapshot(model=pihyst.files.modelfile.model_from_dict(d["model"]),
                        excitation=dict(d["excitation"]), actuator=dict(d["actuator"]),
                        mapping_c=float(d["mapping_c"]), data=data, fit=d.get("fit"), arrays=arrays)
    except pihyst.PihystError as e:
        log.info("warm-up skipped: %s", e)
        return
    for view in (views.loop_view, views.inverse_view, views.mapping_view, views.loading_view):
        try:
            transport.lighten(view(snap)[0], aspect=0.68)
        except pihyst.PihystError:
            continue
        except Exception:  # a bug shows in the tab that draws the view; the warm-up only logs it
            log.exception("warm-up of %s failed", view.__name__)
    log.info("warm-up done in %.2f s", time.perf_counter() - t0)


@functools.cache
def _plotly_js() -> str:
    import plotly

    return (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").read_text(encoding="utf-8")


def send_plotly_js(client: viser.ClientHandle) -> None:
    """Send Plotly's script to a new tab now, as viser does at a tab's first Plotly figure.

    viser 1.1.1 keeps whether it was sent in ``client.gui._setup_plotly_js`` and sends it with a
    ``RunJavascriptMessage``; when either is missing (another viser) nothing is done here and
    viser sends the script itself, later."""
    gui = getattr(client, "gui", None)
    message = getattr(viser_messages, "RunJavascriptMessage", None)
    if message is None or getattr(gui, "_setup_plotly_js", None) is not False:
        return
    try:
        source = _plotly_js()
    except OSError as e:
        log.info("Plotly's script not sent early: %s", e)
        return
    gui._websock_interface.queue_message(message(source=source))
    gui._setup_plotly_js = True


class WorkbenchServer:
    """Serve the workbench.

    Parameters
    ----------
    host, port : where to listen (``port=0`` lets the OS choose; see :attr:`port`).
    session : path of the session file every new tab opens (default: the shipped example
        ``default``).
    sessions_dir : folder of saved sessions (default: :func:`app.resources.default_sessions_dir`,
        ``sessions/`` in a checkout, the per-user data folder when installed). The example
        sessions are always listed and never written.
    allow_origins : origins (``https://host[:port]``) of a reverse proxy in front of the server,
        accepted beside the page's own.
    token : required on every request (``?token=`` or its cookie). Default: none on loopback; a
        new random one (:func:`app.origin.new_token`) for any other ``host``, so that binding
        beyond loopback is never open. :attr:`url` carries it.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *, session: str | Path | None = None,
                 sessions_dir: str | Path | None = None, allow_origins: tuple[str, ...] = (),
                 token: str | None = None):
        if token is None and not origin.is_loopback(host):
            token = origin.new_token()
        self.gate = origin.Gate(allow_origins=tuple(allow_origins), token=token)  # checks the values
        self.store = SessionStore(sessions_dir or resources.default_sessions_dir(), examples=EXAMPLES)
        for p in self.store.clean_temporary(older_than_s=60.0):  # left by writes killed mid-way
            log.info("removed the leftover temporary file %s", p)
        path = Path(session) if session is not None else EXAMPLES / "default.json"
        self.initial = session_read(path)  # regular files only, capped, fully validated
        self.warming = threading.Thread(target=warm, args=(self.initial,), name="warm-up", daemon=True)
        self.warming.start()
        self.tabs: dict[int, Workbench] = {}
        self._gone: set[int] = set()  # tabs that closed before they were built
        self._lock = threading.Lock()
        self.server = viser.ViserServer(host=host, port=port, label="pihyst workbench",
                                        verbose=False)
        origin.register(self.port, self.gate)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "", "::") else host
        if ":" in shown:
            shown = f"[{shown}]"
        query = f"/?token={self.gate.token}" if self.gate.token else ""
        return f"http://{shown}:{self.port}{query}"

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            send_plotly_js(client)
            wb = Workbench(client, self.store, self.initial)
        except Exception as e:  # a bug: tell this tab and the log, keep serving the others
            log.exception("tab %s could not be built", client.client_id)
            client.gui.add_markdown(
                f"**The workbench could not open this tab:** {type(e).__name__}: {markup.text(e)}. "
                "The server and the other tabs keep running; reload to try again."
            )
            return
        with self._lock:
            gone = client.client_id in self._gone
            self._gone.discard(client.client_id)
            if not gone:
                self.tabs[client.client_id] = wb
        if gone:  # the tab closed while it was being built: its threads must not run on
            wb.close()

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            wb = self.tabs.pop(client.client_id, None)
            if wb is None:
                self._gone.add(client.client_id)  # still building (or failed): see _connect
        if wb is not None:
            wb.close()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Close every tab, wait up to ``timeout_s`` for their threads (an autosave being written
        finishes, so no temporary file is left half-written), then stop the server."""
        with self._lock:
            tabs = list(self.tabs.values())
            self.tabs.clear()
        for wb in tabs:
            wb.close()
        deadline = time.monotonic() + timeout_s
        for wb in tabs:
            for t in (wb.threads.autosaver, wb.threads.worker):
                if t.is_alive():
                    t.join(max(0.0, deadline - time.monotonic()))
        port = self.port
        self.server.stop()
        origin.unregister(port)
