"""The viser server of the workbench: one :class:`~app.workbench.Workbench` per browser tab."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import viser

from . import resources, upload_guard
from .session import SessionStore
from .session import read as session_read
from .workbench import Workbench

log = logging.getLogger("app")

EXAMPLES = resources.examples_dir()
upload_guard.install()  # before any client's GUI exists: viser binds its handlers then
LOOPBACK = ("127.0.0.1", "localhost", "::1")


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
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *, session: str | Path | None = None,
                 sessions_dir: str | Path | None = None):
        self.store = SessionStore(sessions_dir or resources.default_sessions_dir(), examples=EXAMPLES)
        for p in self.store.clean_temporary(older_than_s=60.0):  # left by writes killed mid-way
            log.info("removed the leftover temporary file %s", p)
        path = Path(session) if session is not None else EXAMPLES / "default.json"
        self.initial = session_read(path)  # regular files only, capped, fully validated
        self.tabs: dict[int, Workbench] = {}
        self._lock = threading.Lock()
        self.server = viser.ViserServer(host=host, port=port, label="pihyst workbench",
                                        verbose=False)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.port}"

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            wb = Workbench(client, self.store, self.initial)
        except Exception as e:  # a bug: tell this tab and the log, keep serving the others
            log.exception("tab %s could not be built", client.client_id)
            client.gui.add_markdown(
                f"**The workbench could not open this tab:** {type(e).__name__}: {e}. The server "
                "and the other tabs keep running; reload to try again."
            )
            return
        with self._lock:
            self.tabs[client.client_id] = wb

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            wb = self.tabs.pop(client.client_id, None)
        if wb is not None:
            wb.close()

    def stop(self) -> None:
        with self._lock:
            tabs = list(self.tabs.values())
            self.tabs.clear()
        for wb in tabs:
            wb.close()
        self.server.stop()
