"""The tab's status line and its short-lived notifications.

Persistent state (a fit running, the last autosave or its failure, an experiment's progress, the
last error) lives in :class:`StatusLine`, one markdown element at the top of the control panel,
one line per key, updated in place. Events (saved, loaded, fit done, an error) are shown by
:class:`Toasts` as notifications that close themselves; at most :data:`MAX_TOASTS` are on
screen at once (the oldest is closed first), so they never pile up.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

import viser

MAX_TOASTS = 2
INFO_SECONDS = 4.0
ERROR_SECONDS = 10.0
IDLE = "Ready."


class StatusLine:
    """Lines of persistent state, by key, shown in one markdown element.

    Parameters
    ----------
    gui : the tab's ``client.gui``; the element is placed first in the control panel.
    """

    def __init__(self, gui, *, order: float = -1e6):
        self._lock = threading.Lock()
        self._lines: dict[str, str] = {}
        self._shown = IDLE
        self.handle = gui.add_markdown(f"<small>{IDLE}</small>", order=order)

    def set(self, key: str, text: str) -> None:
        """Show ``text`` (markdown, one line) for ``key``, replacing that key's previous text."""
        with self._lock:
            self._lines[key] = " ".join(str(text).split())
            self._render()

    def clear(self, key: str) -> None:
        """Remove ``key``'s line (no-op when absent)."""
        with self._lock:
            if self._lines.pop(key, None) is not None:
                self._render()

    def get(self, key: str) -> str | None:
        """The text shown for ``key``, or None."""
        with self._lock:
            return self._lines.get(key)

    def text(self) -> str:
        """Everything shown, one line per key (``IDLE`` when nothing is)."""
        with self._lock:
            return self._shown

    @contextlib.contextmanager
    def busy(self, key: str, text: str) -> Iterator[None]:
        """``with status.busy("fit", "Fitting..."):`` shows ``text`` while the block runs."""
        self.set(key, text)
        try:
            yield
        finally:
            self.clear(key)

    def _render(self) -> None:
        text = "  \n".join(self._lines.values()) or IDLE
        if text != self._shown:
            self._shown = text
            self.handle.content = f"<small>{text}</small>"


class Toasts:
    """Notifications of one tab that close themselves, at most :data:`MAX_TOASTS` at once."""

    def __init__(self, client: viser.ClientHandle):
        self.client = client
        self._lock = threading.Lock()
        self._open: list = []

    def show(self, title: str, body: str, *, error: bool = False) -> None:
        """A notification that closes itself (errors after ``ERROR_SECONDS``, else
        ``INFO_SECONDS``); the oldest on screen closes when a third would open."""
        seconds = ERROR_SECONDS if error else INFO_SECONDS
        with self._lock:
            now = time.monotonic()
            self._open = [(end, h) for end, h in self._open if end > now]  # closed by their timers
            while len(self._open) >= MAX_TOASTS:
                _, old = self._open.pop(0)
                with contextlib.suppress(Exception):  # the user may have closed it already
                    old.remove()
            h = self.client.add_notification(title, body, color="red" if error else "blue",
                                             auto_close_seconds=seconds)
            self._open.append((now + seconds, h))
