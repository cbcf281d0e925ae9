"""The viser server of the workbench: one :class:`~app.workbench.Workbench` per browser tab.

Only the workbench's own page connects (:mod:`app.origin`: Origin, Host and, beyond loopback, a
token), uploads are bounded by the server's own record (:mod:`app.upload_guard`), and a malformed
client message is dropped without closing its connection (:mod:`app.wire`).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import viser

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
