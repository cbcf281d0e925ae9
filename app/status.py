"""The tab's status line and its short-lived notifications.

Persistent state (a fit running, the last autosave or its failure, an experiment's progress, the
last error) lives in :class:`StatusLine`, one markdown element at the top of the control panel,
one line per key, updated in place. Events (saved, loaded, fit done, an error) are shown by
:class:`Toasts` as notifications that close themselves; at most :data:`MAX_TOASTS` are on
screen at once (the oldest is closed first), so they never pile up.

Text from outside (names, units, column headers, file names, error messages) cannot become
markup here: the status line takes a template written in this package's source and the outside
values separately, and escapes every value with :func:`app.markup.text`; a notification's title
and body are plain text (viser's client shows them as text), cleaned by :func:`app.markup.plain`.
Callers never escape what they pass.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

import viser

from . import markup

MAX_TOASTS = 2
INFO_SECONDS = 4.0
ERROR_SECONDS = 10.0
IDLE = "Ready."
#: Longest outside value (an error message, say) shown in one status line or notification.
MAX_VALUE_CHARS = 600


def fill(template: str, values: dict) -> str:
    """``template.format(**values)`` with every value that is not a number escaped for markdown
    (:func:`app.markup.text`); numbers keep their format specs (``{rmse:.4g}``)."""
    safe = {k: v if isinstance(v, (int, float)) and not isinstance(v, bool)
            else markup.text(v, max_chars=MAX_VALUE_CHARS) for k, v in values.items()}
    return template.format_map(safe)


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

    def set(self, key: str, template: str, /, **values) -> None:
        """Show ``template`` for ``key``, replacing that key's previous line.

        ``template`` is markdown written in this package (one line, ``{name}`` fields);
        ``values`` fill its fields and are shown as text, whatever they contain
        (:func:`fill`): pass every string from outside as a value, never inside the template.
        """
        line = " ".join(fill(template, values).split())
        with self._lock:
            self._lines[key] = line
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
    def busy(self, key: str, template: str, /, **values) -> Iterator[None]:
        """``with status.busy("fit", "Fitting..."):`` shows the line (as :meth:`set`) while the
        block runs."""
        self.set(key, template, **values)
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
        ``INFO_SECONDS``); the oldest on screen closes when a third would open. ``title`` and
        ``body`` are plain text, shown as written (:func:`app.markup.plain`)."""
        title = markup.plain(title)
        body = markup.plain(body, max_chars=MAX_VALUE_CHARS)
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
